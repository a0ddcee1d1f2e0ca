"""The environment contract: what deepqsq reads from an environment beyond gymnasium.

deepqsq works with any gymnasium environment that has ``Discrete`` actions and puts
the propositions of the state entered in ``info["labels"]`` (or comes with a
labeler). An environment can tell deepqsq more by implementing
:class:`TaskEnvironment` on its unwrapped class:

* ``label_names``: every proposition it can produce (formulas and unsafe labels are
  checked against it before training);
* ``default_formula``: the task to train when a config gives none (or None);
* ``label_noise``: the probability that the agent's safety sensor reports the wrong
  safety status of a visited state (Eq. 21's noisy labels; 0 for a perfect sensor);
* ``exact_model()``: its :class:`~deepqsq.models.mdp.ExplicitMDP` (exact evaluation,
  the tabular learner), or None;
* ``grid_geometry()``: rows, columns and cells for value maps and learned safety
  values on grids (:class:`GridGeometry`), or None;
* ``batched(aps, unsafe, n)``: ``n`` copies stepped as arrays for deep mode (a
  :class:`~deepqsq.product.batch_env.BatchEnv`), or None to copy the gymnasium env.

:func:`describe` reads the contract, or gives the defaults of a plain gymnasium
environment (labels from ``info``, no model, no geometry), so the library never
probes an environment's attributes itself. The example environments in the
top-level ``envs`` package implement the contract; deepqsq does not import them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from deepqsq.models.mdp import ExplicitMDP


@dataclass(frozen=True, eq=False)
class GridGeometry:
    """A grid world's cells.

    Attributes:
        rows, cols: Size of the grid.
        cells: int64 ``(S, 2)``: the ``(row, col)`` of each model state.
        obstacle, absorbing: bool ``(rows, cols)``.
        labels: Per cell in row-major order, its propositions.

    """

    rows: int
    cols: int
    cells: np.ndarray
    obstacle: np.ndarray
    absorbing: np.ndarray
    labels: tuple[frozenset[str], ...]

    def state_of_cell(self, row: int, col: int) -> int:
        """The state index of a non-obstacle cell."""
        hits = np.flatnonzero((self.cells[:, 0] == row) & (self.cells[:, 1] == col))
        if not len(hits):
            raise ValueError(f"cell ({row}, {col}) is an obstacle or outside the grid")
        return int(hits[0])


@runtime_checkable
class TaskEnvironment(Protocol):
    """The optional contract of an environment (module docstring)."""

    label_names: tuple[str, ...]
    default_formula: str | None
    label_noise: float

    def exact_model(self) -> ExplicitMDP | None: ...

    def grid_geometry(self) -> GridGeometry | None: ...

    def batched(self, aps: Sequence[str], unsafe: Sequence[str], n: int) -> Any: ...


@dataclass(frozen=True, eq=False)
class EnvironmentView:
    """What deepqsq knows about an environment (:func:`describe`).

    Attributes:
        label_names: The propositions it can produce (None: not declared, taken on trust).
        default_formula: Its default task, or None.
        label_noise: Safety-sensor noise (0: perfect).
        model: Its exact model, or None.
        grid: Its grid geometry, or None.
        batched: ``batched(aps, unsafe, n)`` making array copies, or None.

    """

    label_names: tuple[str, ...] | None
    default_formula: str | None
    label_noise: float
    model: ExplicitMDP | None
    grid: GridGeometry | None
    batched: Callable[[Sequence[str], Sequence[str], int], Any] | None


def describe(env) -> EnvironmentView:
    """The contract of ``env`` (through its wrappers), or a plain env's defaults."""
    base = getattr(env, "unwrapped", env)
    if isinstance(base, TaskEnvironment):
        return EnvironmentView(
            label_names=tuple(base.label_names),
            default_formula=base.default_formula,
            label_noise=float(base.label_noise),
            model=base.exact_model(),
            grid=base.grid_geometry(),
            batched=base.batched,
        )
    names = None
    try:  # a plain env (or one of its wrappers) may still declare its propositions
        names = tuple(env.get_wrapper_attr("label_names"))
    except (AttributeError, TypeError):
        pass
    return EnvironmentView(
        label_names=names, default_formula=None, label_noise=0.0, model=None, grid=None, batched=None
    )
