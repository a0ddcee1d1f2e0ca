"""Grid layouts in the notation of docs/paper.md, environments, and their exact MDP models.

A layout is text, one row per line, tokens separated by spaces:

* ``.`` a free cell; ``#`` an obstacle;
* a comma-separated list of labels, e.g. ``a`` or ``goal1,a``;
* suffix ``*`` marks an absorbing cell (every action stays), e.g. ``b*`` or ``.*``;
* ``S`` marks the start; it may carry labels as ``S:a`` (and ``*``).

Without ``S`` an episode starts in a uniformly random non-obstacle cell (optionally
excluding cells with given labels).

A layout may also carry **walls** between neighbouring cells (``GridLayout.walls``, set
in code: the text notation has none), as the Office world of the Reward Machines
benchmark does: a move across a wall stays in place.

Dynamics (moves that would leave the grid, enter an obstacle or cross a wall stay in
place):

* ``deterministic``: the intended move;
* ``sideways``: the intended move with probability ``p``, each perpendicular move
  with ``(1 - p) / 2`` (the paper's Example 1 uses ``p = 0.8``);
* ``uniform``: with probability ``p`` the move is replaced by one of the four moves
  chosen uniformly at random (so the intended one has ``1 - p + p/4``; the paper's
  Example 2 uses ``p = 0.15``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from deepqsq.errors import LayoutError
from deepqsq.models.mdp import ExplicitMDP

ACTIONS = ("up", "down", "left", "right")
"""Action ``i`` is ``ACTIONS[i]``; the order of the paper's qubit mapping."""

MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int64)
PERPENDICULAR = ((2, 3), (2, 3), (0, 1), (0, 1))
DYNAMICS = ("deterministic", "sideways", "uniform")

_LABEL = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True, eq=False)
class GridLayout:
    """A parsed layout.

    Attributes:
        rows, cols: Grid size.
        obstacle: bool ``(rows, cols)``.
        absorbing: bool ``(rows, cols)``.
        labels: Per cell (row-major), the frozenset of labels.
        start: The ``S`` cell or None.
        walls: Blocked moves ``(row, col, move)`` (``move`` an index of
            :data:`ACTIONS`): that move from that cell stays in place. Empty for
            parsed layouts; see :meth:`with_walls`.

    """

    rows: int
    cols: int
    obstacle: np.ndarray
    absorbing: np.ndarray
    labels: tuple[frozenset[str], ...]
    start: tuple[int, int] | None
    walls: frozenset[tuple[int, int, int]] = frozenset()

    def with_walls(self, walls) -> GridLayout:
        """A copy of the layout with the blocked moves ``walls`` (each ``(row, col, move)``).

        Raises:
            LayoutError: A wall outside the grid or with an unknown move.

        """
        out = set()
        for w in walls:
            r, c, m = (int(x) for x in w)
            if not (0 <= r < self.rows and 0 <= c < self.cols and 0 <= m < len(ACTIONS)):
                raise LayoutError(f"wall {tuple(w)} is outside the {self.rows} x {self.cols} grid or has no move")
            out.add((r, c, m))
        return replace(self, walls=frozenset(out))

    @classmethod
    def parse(cls, layout: str | Sequence[str]) -> GridLayout:
        """Parse layout text (or a list of row strings).

        Raises:
            LayoutError: Naming the row, column and token at fault.

        """
        if isinstance(layout, str):
            lines = layout.splitlines()
        elif isinstance(layout, Sequence) and all(isinstance(r, str) for r in layout):
            lines = list(layout)
        else:
            raise LayoutError("layout must be a string or a list of row strings")
        grid = [ln.split() for ln in lines if ln.strip()]
        if not grid:
            raise LayoutError("layout is empty")
        cols = len(grid[0])
        for r, row in enumerate(grid):
            if len(row) != cols:
                raise LayoutError(f"layout row {r} has {len(row)} cells, row 0 has {cols}")
        rows = len(grid)
        obstacle = np.zeros((rows, cols), dtype=bool)
        absorbing = np.zeros((rows, cols), dtype=bool)
        labels: list[frozenset[str]] = []
        start = None
        for r, row in enumerate(grid):
            for c, token in enumerate(row):
                where = f"layout cell ({r}, {c}) {token!r}"
                tok = token
                if tok == "#":
                    obstacle[r, c] = True
                    labels.append(frozenset())
                    continue
                if tok.endswith("*"):
                    absorbing[r, c] = True
                    tok = tok[:-1]
                if tok == "S" or tok.startswith("S:"):
                    if start is not None:
                        raise LayoutError(f"{where}: a second start cell (the first is {start})")
                    start = (r, c)
                    tok = tok[2:] if tok.startswith("S:") else "."
                if tok in (".", ""):
                    if tok == "" and not absorbing[r, c]:
                        raise LayoutError(f"{where}: empty label list")
                    labels.append(frozenset())
                    continue
                names = tok.split(",")
                for name in names:
                    if not _LABEL.match(name):
                        raise LayoutError(f"{where}: {name!r} is not a label (letters, digits, _)")
                labels.append(frozenset(names))
        if obstacle.all():
            raise LayoutError("layout has no free cell")
        return cls(rows=rows, cols=cols, obstacle=obstacle, absorbing=absorbing, labels=tuple(labels), start=start)

    @property
    def cells(self) -> list[tuple[int, int]]:
        """Non-obstacle cells in row-major order: the MDP states."""
        return [(int(r), int(c)) for r, c in zip(*np.nonzero(~self.obstacle), strict=True)]

    def to_text(self) -> str:
        """The layout in the same notation."""
        out = []
        for r in range(self.rows):
            tokens = []
            for c in range(self.cols):
                if self.obstacle[r, c]:
                    tokens.append("#")
                    continue
                lab = ",".join(sorted(self.labels[r * self.cols + c]))
                if self.start == (r, c):
                    tok = "S" + (f":{lab}" if lab else "")
                else:
                    tok = lab or "."
                tokens.append(tok + ("*" if self.absorbing[r, c] else ""))
            out.append(" ".join(tokens))
        return "\n".join(out)


def move_probabilities(dynamics: str, p: float | None) -> np.ndarray:
    """Float ``(4, 4)``: probability of actual move ``j`` given intended move ``i``.

    Raises:
        LayoutError: For an unknown dynamics name or ``p`` outside ``[0, 1]``.

    """
    if dynamics not in DYNAMICS:
        raise LayoutError(f"dynamics {dynamics!r} is unknown; choose one of {', '.join(DYNAMICS)}")
    if dynamics == "deterministic":
        return np.eye(4)
    if p is None:
        raise LayoutError(f"dynamics {dynamics!r} needs a probability p")
    p = float(p)
    if not 0.0 <= p <= 1.0:
        raise LayoutError(f"p = {p} is not a probability in [0, 1]")
    out = np.zeros((4, 4))
    for i in range(4):
        if dynamics == "sideways":
            out[i, i] = p
            for j in PERPENDICULAR[i]:
                out[i, j] = (1 - p) / 2
        else:
            out[i] = p / 4
            out[i, i] += 1 - p
    return out


def grid_model(
    layout: GridLayout,
    dynamics: str = "deterministic",
    p: float | None = None,
    start_exclude: Sequence[str] = (),
) -> ExplicitMDP:
    """The exact MDP of a grid: states are the non-obstacle cells, row-major.

    Args:
        layout: The parsed layout.
        dynamics: ``deterministic``, ``sideways`` or ``uniform``.
        p: The probability parameter of the stochastic dynamics.
        start_exclude: Labels of cells not to start in when the layout has no ``S``.

    """
    probs = move_probabilities(dynamics, p)
    cells = layout.cells
    index = {cell: i for i, cell in enumerate(cells)}
    src, act, dst, prob = [], [], [], []
    for s, (r, c) in enumerate(cells):
        for a in range(4):
            if layout.absorbing[r, c]:
                src.append(s), act.append(a), dst.append(s), prob.append(1.0)
                continue
            for m in range(4):
                q = probs[a, m]
                if q == 0:
                    continue
                rr, cc = r + MOVES[m, 0], c + MOVES[m, 1]
                ok = 0 <= rr < layout.rows and 0 <= cc < layout.cols and not layout.obstacle[rr, cc]
                ok = ok and (r, c, m) not in layout.walls
                src.append(s), act.append(a), dst.append(index[(rr, cc)] if ok else s), prob.append(q)
    labels = [layout.labels[r * layout.cols + c] for r, c in cells]
    if layout.start is not None:
        initial = np.zeros(len(cells))
        initial[index[layout.start]] = 1.0
    else:
        excluded = frozenset(start_exclude)
        ok = np.array([not (lab & excluded) for lab in labels])
        if not ok.any():
            raise LayoutError(f"every cell carries an excluded start label ({', '.join(sorted(excluded))})")
        initial = ok / ok.sum()
    names = [f"({r},{c})" for r, c in cells]
    return ExplicitMDP.from_arrays(
        ACTIONS,
        np.array(src),
        np.array(act),
        np.array(dst),
        np.array(prob),
        labels,
        initial,
        len(cells),
        names,
    )
