"""``deepqsq/OfficeWorld-v0``: the Office world of the Reward Machines benchmark.

The 12 × 9 office of Toro Icarte et al. (Reward Machines, JAIR 2022; repository
RodrigoToroIcarte/reward_machines): twelve 3 × 3 rooms joined by doors, deterministic
moves, walls that keep the agent in place, the start in the bottom-left room. The
layout, objects and doors are the published ones, in our coordinates: row 0 is the
top row (the published ``y = 8``), column ``x``; a published cell ``(x, y)`` is our
``(8 - y, x)``.

Propositions (the published letters in brackets): ``a``, ``b``, ``c``, ``d`` (the four
corner rooms' marks, ``b`` and ``d`` where the published map has them after its
2021 fix, so that the patrol task visits ``a, b, c, d`` in that order), ``mail`` (``e``),
``coffee`` (``f``, two machines), ``office`` (``g``) and ``plant`` (``n``, six
decorations). Each cell holds at most one; ``info["labels"]`` holds the one of the
cell entered.

Actions ``up, down, left, right`` (:data:`envs.grid.layout.ACTIONS`; the published
order is up, right, down, left, which changes nothing but the indices). Tasks: the
registry's ``office/t1`` ... ``office/t4`` (``deepqsq tasks``); the default is
``office/t3``, the benchmark's single task.

Keyword arguments: ``observation`` (``index``, ``coords``, ``rowcol``; see
:mod:`envs.grid.env`), ``dynamics`` and ``p`` (default deterministic, as published).
"""

from __future__ import annotations

from envs.grid.env import GridWorldEnv, GridWorldVectorEnv
from envs.grid.layout import GridLayout

WIDTH, HEIGHT = 12, 9
"""Columns (published ``x``) and rows (published ``y``)."""

OBJECTS = {
    "a": [(1, 1)],
    "b": [(1, 7)],
    "c": [(10, 7)],
    "d": [(10, 1)],
    "mail": [(7, 4)],
    "coffee": [(8, 2), (3, 6)],
    "office": [(4, 4)],
    "plant": [(4, 1), (7, 1), (4, 7), (7, 7), (1, 4), (10, 4)],
}
"""Published ``(x, y)`` cells of every proposition (``y = 0`` is the bottom row)."""

START = (2, 1)
"""The published start cell ``(x, y)``."""

_UP, _DOWN, _LEFT, _RIGHT = range(4)  # envs.grid.layout.ACTIONS


def _cell(x: int, y: int) -> tuple[int, int]:
    return HEIGHT - 1 - y, x


def office_walls() -> frozenset[tuple[int, int, int]]:
    """The blocked moves ``(row, col, move)``: every room is closed, then the doors
    are opened: between neighbouring rooms of a room row at ``y = 1`` and ``y = 7``
    (none in the middle row), from the middle row up to the top row at
    ``x = 1, 4, 7, 10``, from the bottom row up to the middle row at ``x = 1, 10``.
    120 blocked moves, border included.
    """
    blocked = set()
    for x in range(WIDTH):
        for y0 in (0, 3, 6):
            blocked |= {(x, y0, _DOWN), (x, y0 + 2, _UP)}
    for y in range(HEIGHT):
        for x0 in (0, 3, 6, 9):
            blocked |= {(x0, y, _LEFT), (x0 + 2, y, _RIGHT)}
    for y in (1, 7):
        for x in (2, 5, 8):
            blocked -= {(x, y, _RIGHT), (x + 1, y, _LEFT)}
    for x in (1, 4, 7, 10):
        blocked -= {(x, 5, _UP), (x, 6, _DOWN)}
    for x in (1, 10):
        blocked -= {(x, 2, _UP), (x, 3, _DOWN)}
    return frozenset((*_cell(x, y), m) for x, y, m in blocked)


def office_layout() -> GridLayout:
    """The Office world as a :class:`~envs.grid.layout.GridLayout` with walls."""
    grid = [["." for _ in range(WIDTH)] for _ in range(HEIGHT)]
    for name, cells in OBJECTS.items():
        for x, y in cells:
            r, c = _cell(x, y)
            grid[r][c] = name
    r, c = _cell(*START)
    grid[r][c] = "S"
    return GridLayout.parse([" ".join(row) for row in grid]).with_walls(office_walls())


def _kwargs(kwargs: dict) -> dict:
    from deepqsq.tasks import get_task

    out = dict(kwargs)
    out.setdefault("default_formula", get_task("office/t3").formula)
    out.setdefault("dynamics", "deterministic")
    return dict(layout=office_layout(), **out)


def office_world(**kwargs) -> GridWorldEnv:
    """The Office world (single run); keyword arguments as in the module docstring."""
    return GridWorldEnv(**_kwargs(kwargs))


def office_world_vector(**kwargs) -> GridWorldVectorEnv:
    """The native vector version."""
    return GridWorldVectorEnv(**_kwargs(kwargs))
