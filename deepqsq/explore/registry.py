"""Selectors by name: ``explore.kind`` in a config, or :func:`make_selector` in code.

Each entry names a factory as ``"module:attribute"`` and is imported only when it is
made, so this module imports no selector implementation (the quantum selector lives
in :mod:`deepqsq.quantum` and depends on :mod:`deepqsq.explore`, never the reverse).
A factory takes the exploration schedule and keyword options and returns a
:class:`~deepqsq.explore.selectors.Selector`.

Add your own with :func:`register_selector`; a rank-based exploration needs only a
table for the ``MARKED_TABLE`` primitive (see :mod:`deepqsq.explore.selectors`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from deepqsq.errors import ConfigError
from deepqsq.explore.schedules import Schedule
from deepqsq.explore.selectors import Selector

SELECTORS: dict[str, str | Callable[..., Selector]] = {
    "egreedy": "deepqsq.explore.selectors:EpsilonGreedy",
    "boltzmann": "deepqsq.explore.selectors:Boltzmann",
    "greedy": "deepqsq.explore.selectors:Greedy",
    "quantum": "deepqsq.quantum.selector:QuantumSelector",
}
"""Name -> factory (or its ``"module:attribute"`` path)."""


def register_selector(name: str, factory: str | Callable[..., Selector]) -> None:
    """Make ``name`` available to :func:`make_selector` (and to ``explore.kind``)."""
    SELECTORS[name] = factory


def make_selector(kind: str, schedule: Schedule, **options: Any) -> Selector:
    """The selector ``kind`` with its schedule and options.

    Raises:
        ConfigError: For an unknown name.

    """
    factory = SELECTORS.get(kind)
    if factory is None:
        import difflib

        close = difflib.get_close_matches(kind, list(SELECTORS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"explore.kind = {kind!r} is unknown{hint}; choose one of {', '.join(sorted(SELECTORS))}")
    if isinstance(factory, str):
        module, _, attr = factory.partition(":")
        factory = getattr(importlib.import_module(module), attr)
    return factory(schedule, **options)
