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

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from deepqsq.errors import EnvError
from envs.rm import published_map
from envs.rm.water_maps import MAPS

SIZE = 400.0
"""The box's width and height."""
DT = 0.1
"""Time per step."""
BALL_SPEED = 30.0
"""The balls' speed (the relative velocities are scaled by it plus the agent's top speed)."""
COLOURS = "abcdef"
DIRECTIONS = np.array([(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)])
"""none, up, right, down, left."""


def _read_state(state) -> dict:
    if isinstance(state, (str, Path)):
        try:
            state = json.loads(Path(state).read_text())
        except (OSError, ValueError) as exc:
            raise EnvError(f"water world state {str(state)!r}: {type(exc).__name__}: {exc}") from None
    if not isinstance(state, dict) or "agent" not in state or "balls" not in state:
        raise EnvError("water world state: a mapping with 'agent' and 'balls' is needed")
    try:
        a = state["agent"]
        agent = (np.array(a["pos"], float), np.array(a["vel"], float), float(a["radius"]))
        dv, vmax = float(a.get("vel_delta", 30.0)), float(a.get("vel_max", 90.0))
        balls = [
            (str(b["color"]), np.array(b["pos"], float), np.array(b["vel"], float), float(b["radius"]))
            for b in state["balls"]
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise EnvError(f"water world state: a field is missing or not a number ({exc})") from None
    for colour, pos, vel, _ in balls:
        if colour not in COLOURS or pos.shape != (2,) or vel.shape != (2,):
            raise EnvError(f"water world state: ball {colour!r} needs a colour in {COLOURS} and 2-D pos and vel")
    return {"agent": agent, "dv": dv, "vmax": vmax, "balls": balls}


class WaterWorldEnv(gym.Env):
    """The Water world (single run); see the module docstring."""

    metadata = {"render_modes": []}
    label_names = tuple(COLOURS)
    action_names = ("none", "up", "right", "down", "left")

    def __init__(self, map: int | None = None, state: Any = None, render_mode: str | None = None) -> None:
        s = _read_state(published_map("water world", map, state, "state", MAPS, EnvError) or state)
        self._agent0 = s["agent"]
        self._dv, self._vmax = s["dv"], s["vmax"]
        self.colours = np.array([c for c, *_ in s["balls"]])
        self._pos0 = np.array([p for _, p, _, _ in s["balls"]])
        self._vel0 = np.array([v for _, _, v, _ in s["balls"]])
        self.radius = np.array([r for *_, r in s["balls"]])
        n = len(self.colours)
        self.observation_space = gym.spaces.Box(-2.0, 2.0, shape=(4 + 4 * n,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(5)
        self.render_mode = render_mode
        from deepqsq.tasks import get_task

        self.default_formula = get_task("water/t10").formula

    # ------------------------------------------------------------ dynamics
    def _touching(self) -> np.ndarray:
        d = np.linalg.norm(self.pos - self.agent_pos, axis=1)
        return d <= self.radius + self.agent_radius

    def _features(self) -> np.ndarray:
        out = np.empty(self.observation_space.shape, dtype=np.float32)
        out[0:2] = self.agent_pos / SIZE
        out[2:4] = self.agent_vel / self._vmax
        rel = np.concatenate(
            [(self.pos - self.agent_pos) / SIZE, (self.vel - self.agent_vel) / (BALL_SPEED + self._vmax)], 1
        )
        out[4:] = rel.reshape(-1)
        return out

    @staticmethod
    def _bounce(pos: np.ndarray, vel: np.ndarray, radius) -> None:
        for k in range(2):
            low, high = pos[..., k] - radius < 0, pos[..., k] + radius > SIZE
            pos[..., k] = np.where(low, radius, np.where(high, SIZE - radius, pos[..., k]))
            vel[..., k] = np.where(low | high, -vel[..., k], vel[..., k])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        pos, vel, r = self._agent0
        self.agent_pos, self.agent_vel, self.agent_radius = pos.copy(), vel.copy(), r
        self.pos, self.vel = self._pos0.copy(), self._vel0.copy()
        self._touched = self._touching()
        return self._features(), {"labels": ()}

    def step(self, action):
        a = int(action)
        if not 0 <= a < 5:
            raise ValueError(f"action {action!r} is not in 0-4")
        now = self._touching()
        labels = tuple(sorted(set(self.colours[now & ~self._touched].tolist())))
        self._touched = now
        self.agent_vel = np.clip(self.agent_vel + self._dv * DIRECTIONS[a], -self._vmax, self._vmax)
        self.agent_pos = self.agent_pos + DT * self.agent_vel
        self.pos = self.pos + DT * self.vel
        self._bounce(self.agent_pos, self.agent_vel, self.agent_radius)
        self._bounce(self.pos, self.vel, self.radius)
        return self._features(), 0.0, False, False, {"labels": labels}


def water_world(**kwargs) -> WaterWorldEnv:
    """The Water world (single run)."""
    return WaterWorldEnv(**kwargs)
