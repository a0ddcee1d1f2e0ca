"""``deepqsq/WaterWorld-v0``: the Water world of the Reward Machines benchmark.

A 400 × 400 box with 12 balls, two of each colour ``a`` (red), ``b`` (green), ``c``
(blue), ``d`` (yellow), ``e`` (cyan), ``f`` (magenta), moving at constant speed and
bouncing off the walls; the agent is a ball too, steered by changing its velocity. As
published (Toro Icarte et al., Reward Machines, JAIR 2022; repository
RodrigoToroIcarte/reward_machines), per step of 0.1 time units:

1. the events: the colours of the balls the agent touches now (centres at most the sum
   of the radii apart) that it did not touch after the previous step, so a colour fires
   once per contact, and several can fire at once (``info["labels"]``: the set);
2. the agent's velocity changes by 30 in the action's direction (``none``, ``up``,
   ``right``, ``down``, ``left``: actions 0-4, the published order) and is clipped to
   ±90 per axis;
3. every ball moves by ``0.1 * velocity``; one that crosses a wall is put back against
   it and its velocity across that wall reversed. Balls pass through each other and the
   agent.

The events of a step are read before its move, as the published code reads them (a
contact counts one step after the move that made it). Observations: 52 numbers, the
agent's position over the box size and velocity over 90, then for each ball its
position and velocity relative to the agent's, over the box size and over 120.
Episodes start from the map's fixed state; there is no exact model.

Keyword arguments: ``map`` (0-10, the published maps; default 0) or ``state`` (one map
in the JSON form of :mod:`envs.rm.water_maps`: a mapping with ``agent`` and ``balls``, or
the path of a JSON file holding one).

Tasks: the registry's ``water/t1`` ... ``water/t10`` (``deepqsq tasks water``); the
default is ``water/t10``, the benchmark's single task.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from deepqsq.errors import EnvError
from envs.rm import published_map
from envs.rm.water_maps import MAPS
from envs.rm.water_physics import COLOURS, WaterArrays, colour_labels, read_state

__all__ = ["COLOURS", "WaterArrays", "WaterWorldEnv", "colour_labels", "water_world"]


class WaterWorldEnv(gym.Env):
    """The Water world (single run); see the module docstring.

    Implements the deepqsq environment contract (:mod:`deepqsq.contract`): no exact
    model, no grid, array copies for deep mode (:class:`envs.rm.water_batch.WaterBatchEnv`).
    """

    metadata = {"render_modes": []}
    label_names = tuple(COLOURS)
    action_names = ("none", "up", "right", "down", "left")
    label_noise: float = 0.0

    def __init__(self, map: int | None = None, state: Any = None, render_mode: str | None = None) -> None:
        self.world = WaterArrays(
            read_state(published_map("water world", map, state, "state", MAPS, EnvError) or state), 1
        )
        self.colours = self.world.colours
        self.radius = self.world.radius
        self.agent_radius = self.world.agent_radius
        self.observation_space = gym.spaces.Box(-2.0, 2.0, shape=(self.world.feature_dim,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(5)
        self.render_mode = render_mode
        from deepqsq.tasks import get_task

        self.default_formula = get_task("water/t10").formula

    def exact_model(self):
        """None: the world is continuous (satisfaction is estimated by Monte Carlo)."""
        return None

    def grid_geometry(self):
        """None: not a grid."""
        return None

    def batched(self, aps, unsafe, n: int):
        """``n`` copies of the world stepped as arrays."""
        from envs.rm.water_batch import WaterBatchEnv

        return WaterBatchEnv(self.world.resized(n), aps, unsafe)

    # The state of the one copy (copies; read by tests and renderers).
    agent_pos = property(lambda self: self.world.agent_pos[0].copy())
    agent_vel = property(lambda self: self.world.agent_vel[0].copy())
    pos = property(lambda self: self.world.pos[0].copy())
    vel = property(lambda self: self.world.vel[0].copy())

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.world.reset(np.arange(1))
        return self.world.features()[0], {"labels": ()}

    def step(self, action):
        a = int(action)
        if not 0 <= a < 5:
            raise ValueError(f"action {action!r} is not in 0-4")
        fired = self.world.step(np.array([a]), np.arange(1))
        labels = colour_labels(int(self.world.colour_masks(fired)[0]))
        return self.world.features()[0], 0.0, False, False, {"labels": labels}


def water_world(**kwargs) -> WaterWorldEnv:
    """The Water world (single run)."""
    return WaterWorldEnv(**kwargs)
