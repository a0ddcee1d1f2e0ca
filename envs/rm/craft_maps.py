"""The 11 Craft world maps of the Reward Machines benchmark, as published.

``reward_machines/envs/grids/maps/map_0.txt`` ... ``map_10.txt`` of the repository
RodrigoToroIcarte/reward_machines (Toro Icarte et al., JAIR 2022), kept as package data in
``envs/rm/maps/craft.json`` (a list of rows per map). :data:`MAPS` gives one string per
map in the published format: ``X`` a wall, ``A`` the start, a letter an object, a space a
free cell, each row ended by a newline; 41 × 41, the start in the centre.
"""

from __future__ import annotations

from envs.rm import load_maps

MAPS: tuple[str, ...] = tuple("".join(f"{row}\n" for row in rows) for rows in load_maps("craft"))
