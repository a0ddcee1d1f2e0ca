"""The 11 Water world maps of the Reward Machines benchmark, as published.

The initial agent and ball states of ``reward_machines/envs/water/maps/world_0.pkl`` ...
``world_10.pkl`` of the repository RodrigoToroIcarte/reward_machines (Toro Icarte et al.,
JAIR 2022), converted from the pickles and kept as package data in
``envs/rm/maps/water.json``: per map the agent (``pos``, ``vel``, ``radius``,
``vel_delta``, ``vel_max``) and 12 balls (``color``, ``pos``, ``vel``, ``radius``), two of
each colour ``a`` - ``f``, in a 400 × 400 box. A map of the user's (``state=``) takes the
same JSON form.
"""

from __future__ import annotations

from envs.rm import load_maps

MAPS: tuple[dict, ...] = tuple(load_maps("water"))
