"""``deepqsq/ExplicitMDP-v0``: an explicit-MDP JSON file or PRISM model as an environment."""

from __future__ import annotations

import os

from deepqsq.models.mdp import ExplicitMDP
from envs.model_env import ModelEnv, ModelVectorEnv


def load_model(
    path: str | os.PathLike | None = None, model: ExplicitMDP | None = None, kind: str = "explicit", constants: str = ""
) -> ExplicitMDP:
    """The model given directly, or loaded from ``path``.

    Args:
        path: A model file.
        model: A model object (instead of ``path``).
        kind: ``explicit`` (JSON, :mod:`deepqsq.models.explicit`) or ``prism``.
        constants: Values of a PRISM model's undefined constants, ``"N=3,p=0.5"``.

    """
    if model is not None:
        return model
    if path is None:
        raise ValueError("give either path= or model=")
    if kind == "prism":
        from deepqsq.models.prism import load

        return load(path, constants=constants)
    if kind != "explicit":
        from deepqsq.errors import EnvError

        raise EnvError(f"kind {kind!r} is unknown; choose explicit or prism")
    from deepqsq.models.explicit import load

    return load(path)


def explicit_mdp(path=None, model=None, kind: str = "explicit", constants: str = "", render_mode=None) -> ModelEnv:
    """A single-run environment over an explicit model."""
    return ModelEnv(load_model(path, model, kind, constants), render_mode=render_mode)


def explicit_mdp_vector(
    path=None,
    model=None,
    kind: str = "explicit",
    constants: str = "",
    num_envs: int = 1,
    max_episode_steps=None,
    render_mode=None,
) -> ModelVectorEnv:
    """The native vector version."""
    return ModelVectorEnv(
        load_model(path, model, kind, constants), num_envs=num_envs, max_episode_steps=max_episode_steps
    )
