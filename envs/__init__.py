"""deepqsq's environments, registered with gymnasium on import.

Ids (namespace ``deepqsq``, version 0):

* ``deepqsq/GridWorld-v0``: the grid family (kwargs ``layout``, ``dynamics``, ``p``,
  ``start_exclude``, ``observation``).
* ``deepqsq/SafeAbsorbingGrid-v0``: the paper's Example 1 (kwarg ``stochastic``).
* ``deepqsq/SlipperyGrid-v0``: the paper's Example 2 (kwarg ``p``, default 0.15).
* ``deepqsq/ExplicitMDP-v0``: an explicit model (kwargs ``path`` or ``model``,
  ``kind`` = ``explicit`` or ``prism``, ``constants``).
* ``deepqsq/LargeSlipperyGrid-v0``: generated grids of any size (kwargs ``size``,
  ``seed``, ``layout``, ``dynamics``, ``p``, ...).
* ``deepqsq/ContinuousNav-v0``: a point robot in the unit square with labelled
  regions and ``headings`` (4, 8, 16, 32) actions; no exact model.
* ``deepqsq/OfficeWorld-v0``: the Office world of the Reward Machines benchmark
  (12 × 9, rooms and doors; tasks ``office/t1`` ... ``office/t4`` of the registry).
* ``deepqsq/CraftWorld-v0``: the Craft world of the same benchmark (41 × 41, kwargs
  ``map`` 0-10 or ``layout``; tasks ``craft/t1`` ... ``craft/t10``).
* ``deepqsq/WaterWorld-v0``: the Water world of the same benchmark (continuous, 12
  balls, kwargs ``map`` 0-10 or ``state``; tasks ``water/t1`` ... ``water/t10``).

Every id has a native vector version: ``gymnasium.make_vec(id, num_envs=n)``.
``gymnasium.make("envs:deepqsq/GridWorld-v0", ...)`` imports this package on the fly;
deepqsq itself finds it through the ``deepqsq.envs`` entry point of the project's
``pyproject.toml`` (:func:`register_all`), without importing it by name. The
environments implement deepqsq's environment contract (:mod:`deepqsq.contract`): the
paper's grids declare their default formulas, the grid worlds their geometry.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

_ENVS = {
    "deepqsq/GridWorld-v0": ("envs.grid.env:GridWorldEnv", "envs.grid.env:GridWorldVectorEnv"),
    "deepqsq/SafeAbsorbingGrid-v0": (
        "envs.grid.paper:safe_absorbing_grid",
        "envs.grid.paper:safe_absorbing_grid_vector",
    ),
    "deepqsq/SlipperyGrid-v0": ("envs.grid.paper:slippery_grid", "envs.grid.paper:slippery_grid_vector"),
    "deepqsq/ExplicitMDP-v0": ("envs.explicit:explicit_mdp", "envs.explicit:explicit_mdp_vector"),
    "deepqsq/LargeSlipperyGrid-v0": (
        "envs.grid.large:large_slippery_grid",
        "envs.grid.large:large_slippery_grid_vector",
    ),
    "deepqsq/ContinuousNav-v0": ("envs.nav.env:ContinuousNavEnv", "envs.nav.env:ContinuousNavVectorEnv"),
    "deepqsq/OfficeWorld-v0": ("envs.rm.office:office_world", "envs.rm.office:office_world_vector"),
    "deepqsq/CraftWorld-v0": ("envs.rm.craft:craft_world", "envs.rm.craft:craft_world_vector"),
    "deepqsq/WaterWorld-v0": ("envs.rm.water:WaterWorldEnv", "envs.rm.water_batch:WaterWorldVectorEnv"),
}


def register_all() -> None:
    """Register the ids (idempotent)."""
    for env_id, (entry, vector_entry) in _ENVS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry, vector_entry_point=vector_entry)


register_all()
