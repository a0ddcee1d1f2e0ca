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

Every id has a native vector version: ``gymnasium.make_vec(id, num_envs=n)``.
``gymnasium.make("envs:deepqsq/GridWorld-v0", ...)`` imports this package on the fly.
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
}


def register_all() -> None:
    """Register the ids (idempotent)."""
    for env_id, (entry, vector_entry) in _ENVS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry, vector_entry_point=vector_entry)


register_all()


def default_formula(env_id: str) -> str | None:
    """The paper's task for the paper's grids (None for other ids)."""
    from envs.grid.paper import PHI1, PHI2

    two_goals = "GF goal1 & GF goal2 & G !unsafe"
    return {
        "deepqsq/SafeAbsorbingGrid-v0": PHI1,
        "deepqsq/SlipperyGrid-v0": PHI2,
        "deepqsq/LargeSlipperyGrid-v0": two_goals,
        "deepqsq/ContinuousNav-v0": two_goals,
    }.get(env_id)
