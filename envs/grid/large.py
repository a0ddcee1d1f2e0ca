"""``deepqsq/LargeSlipperyGrid-v0``: Example-2-like grids of any size, from a seed.

Keyword arguments: ``size`` (rows = columns, default 20), ``seed`` (layout seed),
``layout`` (layout text instead of a generated one), ``dynamics`` (default
``sideways``), ``p`` (default 0.85), ``unsafe_fraction`` (0.04), ``obstacle_fraction``
(0.0), ``random_start`` (False: start at ``S``; True: a random cell that is not
unsafe), ``observation``. Task: ``GF goal1 & GF goal2 & G !unsafe`` or the paper's φ2.

The default dynamics are "sideways" slips (0.85 intended, 0.075 to each side): with
the paper's uniform slips every policy eventually steps on an unsafe cell, so Pmax
would be 0 and could not rank policies (docs/paper.md R10); ``dynamics="uniform",
p=0.15`` gives the paper's law.
"""

from __future__ import annotations

from typing import Any

from envs.grid.env import GridWorldEnv, GridWorldVectorEnv
from envs.grid.generate import random_layout

TWO_GOALS = "GF goal1 & GF goal2 & G !unsafe"
"""The default task of the large grids: visit both goals infinitely often, never unsafe."""


def _kwargs(
    size, seed, layout, dynamics, p, unsafe_fraction, obstacle_fraction, random_start, kwargs
) -> dict[str, Any]:
    text = layout if layout is not None else random_layout(size, size, seed, unsafe_fraction, obstacle_fraction)
    if random_start:  # no S: episodes start in a random cell that is not unsafe
        text = "\n".join(" ".join("." if t == "S" else t for t in row.split()) for row in text.splitlines())
        kwargs = dict(kwargs, start_exclude=kwargs.get("start_exclude", ("unsafe",)))
    kwargs = dict(kwargs)
    kwargs.setdefault("default_formula", TWO_GOALS)
    return dict(layout=text, dynamics=dynamics, p=p, **kwargs)


def large_slippery_grid(
    size=20,
    seed=0,
    layout=None,
    dynamics="sideways",
    p=0.85,
    unsafe_fraction=0.04,
    obstacle_fraction=0.0,
    random_start=False,
    **kwargs,
) -> GridWorldEnv:
    """A generated large grid (single run)."""
    args = (size, seed, layout, dynamics, p, unsafe_fraction, obstacle_fraction, random_start, kwargs)
    return GridWorldEnv(**_kwargs(*args))


def large_slippery_grid_vector(
    size=20,
    seed=0,
    layout=None,
    dynamics="sideways",
    p=0.85,
    unsafe_fraction=0.04,
    obstacle_fraction=0.0,
    random_start=False,
    **kwargs,
) -> GridWorldVectorEnv:
    """The native vector version."""
    args = (size, seed, layout, dynamics, p, unsafe_fraction, obstacle_fraction, random_start, kwargs)
    return GridWorldVectorEnv(**_kwargs(*args))
