"""Random grid layouts from a seed (large benchmark grids)."""

from __future__ import annotations

import numpy as np

from deepqsq.errors import LayoutError


def random_layout(
    rows: int,
    cols: int,
    seed: int = 0,
    unsafe_fraction: float = 0.04,
    obstacle_fraction: float = 0.0,
    block: int = 2,
) -> str:
    """A layout with ``S`` in the top-right corner, ``goal1`` in the middle, a
    ``goal2`` block in the bottom-left corner and ``block x block`` squares of
    ``unsafe`` (and optionally obstacles) scattered at random elsewhere, like a
    larger Example 2.

    Args:
        rows, cols: Size (at least 4 x 4).
        seed: Layout seed.
        unsafe_fraction: Approximate share of unsafe cells.
        obstacle_fraction: Approximate share of obstacle cells.
        block: Side of the unsafe / obstacle squares.

    """
    if rows < 4 or cols < 4:
        raise LayoutError(f"random layouts need at least 4 x 4 cells, got {rows} x {cols}")
    for name, frac in (("unsafe_fraction", unsafe_fraction), ("obstacle_fraction", obstacle_fraction)):
        if not 0.0 <= frac < 0.5:
            raise LayoutError(f"{name} = {frac} must lie in [0, 0.5)")
    rng = np.random.default_rng(seed)
    grid = np.full((rows, cols), ".", dtype=object)
    keep_free = np.zeros((rows, cols), dtype=bool)
    start = (0, cols - 1)
    goal1 = (rows // 2, cols // 2)
    g2 = [(r, c) for r in range(rows - 2, rows) for c in range(2)]
    for r, c in [start, goal1, *g2]:
        keep_free[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    for token, frac in (("unsafe", unsafe_fraction), ("#", obstacle_fraction)):
        target = int(round(frac * rows * cols))
        placed = 0
        for _ in range(100 * (target + 1)):
            if placed >= target:
                break
            r = int(rng.integers(0, rows - block + 1))
            c = int(rng.integers(0, cols - block + 1))
            patch = (slice(r, r + block), slice(c, c + block))
            if keep_free[patch].any() or (grid[patch] != ".").any():
                continue
            grid[patch] = token
            placed += block * block
    grid[start] = "S"
    grid[goal1] = "goal1"
    for r, c in g2:
        grid[r, c] = "goal2"
    return "\n".join(" ".join(row) for row in grid) + "\n"
