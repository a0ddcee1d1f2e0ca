"""Frozen-lake layouts: multi-goal grids with traps and absorbing holes, from a seed.

These are the hard cases for exact evaluation: with slips to the sides, many
policies drift for a very long time before they reach anything, so the linear
systems of their Markov chains are numerically meaningless and only qualitative
analysis plus a sound iterative method gives correct values (docs/evaluation.md).
They are used by the tests of the exact evaluator and by ``scripts/bench/exact.py``.

Labels: ``g0`` ... ``g{k-1}`` (goals), ``t0`` and ``t1`` (two kinds of trap: the task
:data:`TRAP_TASK` forbids seeing both), ``hole`` (absorbing cells, suffix ``*``).
The start ``S`` is the bottom-left cell.
"""

from __future__ import annotations

import numpy as np

from deepqsq.errors import LayoutError

TRAP_TASK = "(F g0) & (F g1) & (F g2) & G(t0 -> G !t1) & G(t1 -> G !t0)"
"""Visit three goals, and never see a ``t1`` cell after a ``t0`` cell or the reverse."""


def corner_lake(rows: int, cols: int) -> str:
    """The fixed multi-goal layout with goals in two corners and traps near the top-left.

    ``g0`` at (1, cols-2) and (rows-2, 1), ``g1`` at (0, 1) and (rows-1, cols-1), ``g2``
    at (2, 2), ``t0`` at (3, 0), (3, 2), (3, 3), ``t1`` at (0, 2), (0, 3), (3, 2) and the
    start (rows-1, 0). No holes. At least 6 x 6.
    """
    if rows < 6 or cols < 6:
        raise LayoutError(f"corner lakes need at least 6 x 6 cells, got {rows} x {cols}")
    labels: dict[tuple[int, int], list[str]] = {}
    places = {
        "g0": [(1, cols - 2), (rows - 2, 1)],
        "g1": [(0, 1), (rows - 1, cols - 1)],
        "g2": [(2, 2)],
        "t0": [(3, 0), (3, 2), (3, 3)],
        "t1": [(0, 2), (0, 3), (3, 2), (rows - 1, 0)],
    }
    for name, cells in places.items():
        for cell in cells:
            labels.setdefault(cell, []).append(name)
    return _text(rows, cols, labels, set(), (rows - 1, 0))


def random_lake(
    rows: int,
    cols: int,
    seed: int = 0,
    hole_fraction: float = 0.1,
    goals: int = 3,
    traps: int = 3,
) -> str:
    """A random frozen lake: ``goals`` goal cells ``g0..``, ``traps`` cells of each of
    ``t0`` and ``t1``, and a share ``hole_fraction`` of absorbing ``hole`` cells, all at
    distinct random cells other than the start (bottom-left).
    """
    if rows < 3 or cols < 3:
        raise LayoutError(f"random lakes need at least 3 x 3 cells, got {rows} x {cols}")
    if not 0.0 <= hole_fraction < 0.5:
        raise LayoutError(f"hole_fraction = {hole_fraction} must lie in [0, 0.5)")
    n_holes = int(round(hole_fraction * rows * cols))
    need = goals + 2 * traps + n_holes
    if need > rows * cols - 1:
        raise LayoutError(f"{need} special cells do not fit a {rows} x {cols} lake")
    rng = np.random.default_rng(seed)
    start = (rows - 1, 0)
    free = [(r, c) for r in range(rows) for c in range(cols) if (r, c) != start]
    picks = [free[i] for i in rng.permutation(len(free))[:need]]
    labels: dict[tuple[int, int], list[str]] = {}
    for k in range(goals):
        labels[picks[k]] = [f"g{k}"]
    for k in range(traps):
        labels[picks[goals + k]] = ["t0"]
        labels[picks[goals + traps + k]] = ["t1"]
    holes = set(picks[goals + 2 * traps :])
    return _text(rows, cols, labels, holes, start)


def _text(rows: int, cols: int, labels: dict, holes: set, start: tuple[int, int]) -> str:
    lines = []
    for r in range(rows):
        tokens = []
        for c in range(cols):
            names = list(labels.get((r, c), []))
            if (r, c) in holes:
                names.append("hole")
            tok = ",".join(names) or "."
            if (r, c) == start:
                tok = "S" + (f":{tok}" if names else "")
            tokens.append(tok + ("*" if (r, c) in holes else ""))
        lines.append(" ".join(tokens))
    return "\n".join(lines) + "\n"
