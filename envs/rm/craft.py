"""``deepqsq/CraftWorld-v0``: the Craft world of the Reward Machines benchmark.

The 41 × 41 Minecraft-like world of Toro Icarte et al. (Reward Machines, JAIR 2022;
repository RodrigoToroIcarte/reward_machines): a walled square with objects ``a`` ...
``h`` (five or two of each), deterministic moves, walls that keep the agent in place,
every episode starting in the centre. The 11 published maps are package data read by
:mod:`envs.rm.craft_maps`; the benchmark trains on maps 1-10.

The keyword arguments are:

* ``map``: 0-10, a published map (default 0);
* ``layout``: instead, a map in the published text format (``X`` a wall, ``A`` the
  start, a lowercase letter an object, a space a free cell) or the path of such a file;
* ``observation``, ``dynamics``, ``p``: as for every grid world (:mod:`envs.grid.env`;
  default deterministic, as published).

Propositions: the letters of the map (``info["labels"]`` holds the one of the cell
entered). Actions ``up, down, left, right`` (published: up, right, down, left). Tasks:
the registry's ``craft/t1`` ... ``craft/t10`` (``deepqsq tasks craft``); the default is
``craft/t10``, the benchmark's single task.
"""

from __future__ import annotations

from pathlib import Path

from deepqsq.errors import LayoutError
from envs.grid.env import GridWorldEnv, GridWorldVectorEnv
from envs.rm import published_map
from envs.rm.craft_maps import MAPS


def parse_craft_map(text: str) -> str:
    """The published map format as our layout notation (:mod:`envs.grid.layout`).

    Raises:
        LayoutError: Rows of different widths, no or several starts, or a character
            that is neither a wall, the start, a space nor a lowercase letter.

    """
    rows = [ln.rstrip("\r") for ln in text.split("\n")]
    rows = [r for r in rows if r.strip()]
    if not rows:
        raise LayoutError("craft map: empty")
    width = len(rows[0])
    out, starts = [], 0
    for r, row in enumerate(rows):
        if len(row) != width:
            raise LayoutError(f"craft map row {r} has {len(row)} characters, row 0 has {width}")
        tokens = []
        for c, ch in enumerate(row):
            if ch == "X":
                tokens.append("#")
            elif ch == " ":
                tokens.append(".")
            elif ch == "A":
                tokens.append("S")
                starts += 1
            elif ch.isascii() and ch.islower():
                tokens.append(ch)
            else:
                raise LayoutError(f"craft map cell ({r}, {c}) {ch!r}: not X, A, a space or a lowercase letter")
        out.append(" ".join(tokens))
    if starts != 1:
        raise LayoutError(f"craft map: {starts} start cells 'A' (one is needed)")
    return "\n".join(out)


def _kwargs(map: int | None, layout: str | None, kwargs: dict) -> dict:
    from deepqsq.tasks import get_task

    text = published_map("craft world", map, layout, "layout", MAPS, LayoutError)
    if text is None:
        text = layout
        if "\n" not in layout and Path(layout).is_file():
            text = Path(layout).read_text()
    out = dict(kwargs)
    out.setdefault("default_formula", get_task("craft/t10").formula)
    out.setdefault("dynamics", "deterministic")
    return dict(layout=parse_craft_map(text), **out)


def craft_world(map: int | None = None, layout: str | None = None, **kwargs) -> GridWorldEnv:
    """The Craft world (single run); keyword arguments as in the module docstring."""
    return GridWorldEnv(**_kwargs(map, layout, kwargs))


def craft_world_vector(map: int | None = None, layout: str | None = None, **kwargs) -> GridWorldVectorEnv:
    """The native vector version."""
    return GridWorldVectorEnv(**_kwargs(map, layout, kwargs))
