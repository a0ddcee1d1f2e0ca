"""The worlds of the Reward Machines benchmark (Toro Icarte et al., JAIR 2022).

The published Water and Craft maps are package data, ``envs/rm/maps/water.json`` and
``envs/rm/maps/craft.json`` (read by :func:`load_maps`; :mod:`envs.rm.water_maps` and
:mod:`envs.rm.craft_maps` give them in the form the worlds take).
"""

from __future__ import annotations

import json
from importlib.resources import files


def load_maps(world: str) -> list:
    """The ``maps`` list of the package data file ``envs/rm/maps/<world>.json``.

    Args:
        world: ``"water"`` or ``"craft"``.

    """
    return json.loads((files(__name__) / "maps" / f"{world}.json").read_text(encoding="utf-8"))["maps"]


def published_map(world: str, index, other, other_name: str, maps, error: type[Exception]):
    """The published map ``index`` (default 0) of ``world``, or None when ``other`` (a
    map of the user's, keyword ``other_name``) is given instead.

    Raises:
        error: Both given, or an index outside the published maps.

    """
    if index is not None and other is not None:
        raise error(f"{world}: give map or {other_name}, not both")
    if other is not None:
        return None
    m = 0 if index is None else index
    if not (isinstance(m, int) and 0 <= m < len(maps)):
        raise error(f"{world}: map = {m!r}; the published maps are 0-{len(maps) - 1}")
    return maps[m]
