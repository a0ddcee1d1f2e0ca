"""Resolving environment specifications: registered ids, ``explicit:PATH``, ``prism:PATH``.

* ``deepqsq/SafeAbsorbingGrid-v0`` (or any gymnasium id): made with ``gymnasium.make``.
  Environment packages register their ids through the ``deepqsq.envs`` entry-point
  group (this project's ``envs`` package does, see ``pyproject.toml``); every entry
  point is loaded once before the first ``make``, so deepqsq never imports an
  environment package by name and a package of yours can register the same way.
* ``package.module:Name-v0``: the module is imported first (it registers the id),
  as with ``gymnasium.make``; for your own environments.
* ``explicit:PATH``: an explicit-MDP JSON file (:mod:`deepqsq.models.explicit`), made
  as ``deepqsq/ExplicitMDP-v0`` with ``path=PATH``.
* ``prism:PATH``: a PRISM model through stormpy (:mod:`deepqsq.models.prism`), the same
  with ``kind="prism"``.

The contract an environment can implement to give deepqsq its exact model, labels and
geometry is :mod:`deepqsq.contract`.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

from deepqsq.errors import DeepqsqError, EnvError, one_line
from deepqsq.models.mdp import ExplicitMDP

ENTRY_POINTS = "deepqsq.envs"
"""The entry-point group of environment packages: each entry is a function that
registers the package's gymnasium ids."""

_loaded = False


def load_environment_plugins() -> None:
    """Call every ``deepqsq.envs`` entry point once (they register gymnasium ids)."""
    global _loaded
    if _loaded:
        return
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        try:
            ep.load()()
        except Exception as exc:  # a broken plugin must not break every other environment
            import warnings

            warnings.warn(f"environment plugin {ep.name!r} ({ep.value}) failed: {one_line(exc)}", stacklevel=2)
    _loaded = True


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

    load_environment_plugins()
    kwargs = dict(kwargs or {})
    if spec.startswith("explicit:") or spec.startswith("prism:"):
        kind, path = spec.split(":", 1)
        kwargs.update(path=path, kind=kind)
        spec = "deepqsq/ExplicitMDP-v0"
        if spec not in gym.registry:
            raise EnvError(f"{kind}:PATH needs the environment {spec!r}; is the deepqsq package installed?")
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
    from deepqsq.contract import describe

    return describe(env).model


def require_model(env, spec: str) -> ExplicitMDP:
    """The exact model, or an :class:`EnvError` naming the environment."""
    model = exact_model(env)
    if model is None:
        raise EnvError(f"environment {spec!r} has no exact model (needed for exact evaluation)")
    return model


def undeclared(model: ExplicitMDP | None, names: Iterable[str], spec: str) -> str | None:
    """The propositions among ``names`` that a model declaring its labels does not declare.

    Models read from files declare their labels (``ExplicitMDP.declared``: every PRISM
    ``label``, an explicit-MDP file's labels and ``propositions``); a name outside them
    is a typo, not a proposition that happens to be false.

    Returns:
        None if every name is declared or the model declares nothing (grids, gym envs);
        else one line for an error message: the names, a did-you-mean suggestion for
        each that is close to a declared label (or, for ``ork`` beside a label ``Fork``,
        how Spot read it and the quoting that fixes it), and the declared labels.

    """
    if model is None or model.declared is None:
        return None
    missing = sorted(set(names) - model.declared)
    if not missing:
        return None
    declared = sorted(model.declared)
    parts = []
    for name in missing:
        # Spot reads a name that starts with F, G or X before an identifier as operators:
        # label "Fork" written bare is F(ork).
        glued = [d for d in declared if len(d) > len(name) and d.endswith(name) and set(d[: -len(name)]) <= set("FGX")]
        if glued:
            d = glued[0]
            ops = " ".join(d[: -len(name)])
            parts.append(f'{name!r} (Spot reads {d} as {ops} {name}: write the label in double quotes, "{d}")')
            continue
        close = difflib.get_close_matches(name, declared, n=1) or difflib.get_close_matches(
            name.lower(), [d.lower() for d in declared], n=1
        )
        if close and close[0] not in declared:  # matched case-insensitively: report the declared spelling
            close = [next(d for d in declared if d.lower() == close[0])]
        parts.append(f"{name!r} (did you mean {close[0]!r}?)" if close else repr(name))
    labels = ", ".join(declared) if declared else "none"
    return f"{', '.join(parts)}, which {spec} does not declare (its labels: {labels})"
