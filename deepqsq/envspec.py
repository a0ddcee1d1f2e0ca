"""Resolving environment specifications: registered ids, ``explicit:PATH``, ``prism:PATH``.

* ``deepqsq/SafeAbsorbingGrid-v0`` (or any gymnasium id): made with ``gymnasium.make``;
  the ``envs`` package is imported first so that deepqsq's ids are registered.
* ``package.module:Name-v0``: the module is imported first (it registers the id),
  as with ``gymnasium.make``; for your own environments.
* ``explicit:PATH``: an explicit-MDP JSON file (:mod:`deepqsq.models.explicit`).
* ``prism:PATH``: a PRISM model through stormpy (:mod:`deepqsq.models.prism`).
"""

from __future__ import annotations

import difflib
from typing import Any

from deepqsq.errors import DeepqsqError, EnvError, one_line
from deepqsq.models.mdp import ExplicitMDP


def make_env(spec: str, kwargs: dict[str, Any] | None = None, **make_kwargs: Any):
    """Make a single-run environment from a specification.

    Args:
        spec: A gymnasium id, ``explicit:PATH`` or ``prism:PATH``.
        kwargs: Keyword arguments for the environment's constructor.
        make_kwargs: Extra arguments for ``gymnasium.make`` (e.g. ``max_episode_steps``).

    Raises:
        EnvError: For an unknown id or arguments the environment rejects.
        ModelError: For a bad model file.

    """
    import gymnasium as gym

    import envs  # noqa: F401  (registers deepqsq's ids)

    kwargs = dict(kwargs or {})
    if spec.startswith("explicit:") or spec.startswith("prism:"):
        kind, path = spec.split(":", 1)
        from envs.explicit import explicit_mdp

        env = explicit_mdp(path=path, kind=kind, **kwargs)
        if make_kwargs.get("max_episode_steps"):
            env = gym.wrappers.TimeLimit(env, make_kwargs["max_episode_steps"])
        return env
    if ":" in spec:  # "package.module:Name-v0": import the module that registers the id
        module, spec = spec.split(":", 1)
        import importlib

        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise EnvError(f"cannot import module {module!r} for environment {spec!r}: {one_line(exc)}") from None
    if spec not in gym.registry:
        close = difflib.get_close_matches(spec, list(gym.registry), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise EnvError(f"unknown environment {spec!r}{hint} (use a registered id, explicit:PATH or prism:PATH)")
    try:
        return gym.make(spec, disable_env_checker=True, **kwargs, **make_kwargs)
    except DeepqsqError:
        raise
    except TypeError as exc:
        detail = one_line(exc).split(" was raised from the environment creator")[0]
        raise EnvError(f"environment {spec!r} rejects its arguments: {detail}") from None


def exact_model(env) -> ExplicitMDP | None:
    """The exact model behind an environment (through wrappers), if it has one."""
    return getattr(env.unwrapped, "model", None)


def require_model(env, spec: str) -> ExplicitMDP:
    """The exact model, or an :class:`EnvError` naming the environment."""
    model = exact_model(env)
    if model is None:
        raise EnvError(f"environment {spec!r} has no exact model (needed for exact evaluation)")
    return model
