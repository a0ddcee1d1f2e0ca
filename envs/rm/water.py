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


class WaterArrays:
    """The physics of ``n`` copies of one map, as arrays (the one implementation: the
    single env is ``n = 1``, deep mode's copies and the vector env are more rows).

    Args:
        s: A map as :func:`_read_state` returns it.
        n: Copies.

    Attributes:
        agent_pos, agent_vel: float ``(n, 2)``.
        pos, vel: float ``(n, B, 2)``: the balls.
        touched: bool ``(n, B)``: the balls the agent touched after the previous step.

    """

    def __init__(self, s: dict, n: int) -> None:
        self.map = s
        self.n = int(n)
        self.dv, self.vmax = s["dv"], s["vmax"]
        pos, vel, r = s["agent"]
        self._agent0 = (np.asarray(pos, float), np.asarray(vel, float))
        self.agent_radius = float(r)
        self.colours = np.array([c for c, *_ in s["balls"]])
        self.colour_index = np.array([COLOURS.index(c) for c in self.colours], dtype=np.int64)
        self._pos0 = np.array([p for _, p, _, _ in s["balls"]], dtype=float)
        self._vel0 = np.array([v for _, _, v, _ in s["balls"]], dtype=float)
        self.radius = np.array([r for *_, r in s["balls"]], dtype=float)
        b = len(self.colours)
        self.feature_dim = 4 + 4 * b
        self.agent_pos = np.zeros((self.n, 2))
        self.agent_vel = np.zeros((self.n, 2))
        self.pos = np.zeros((self.n, b, 2))
        self.vel = np.zeros((self.n, b, 2))
        self.touched = np.zeros((self.n, b), dtype=bool)
        self.reset(np.arange(self.n))

    def resized(self, n: int) -> WaterArrays:
        """``n`` fresh copies of the same map."""
        return WaterArrays(self.map, n)

    def _touching(self, rows: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(self.pos[rows] - self.agent_pos[rows, None, :], axis=2)
        return d <= self.radius + self.agent_radius

    def reset(self, rows: np.ndarray) -> None:
        """Put ``rows`` back in the map's start state."""
        self.agent_pos[rows], self.agent_vel[rows] = self._agent0
        self.pos[rows], self.vel[rows] = self._pos0, self._vel0
        self.touched[rows] = self._touching(rows)

    @staticmethod
    def _bounce(pos: np.ndarray, vel: np.ndarray, radius) -> None:
        for k in range(2):
            low, high = pos[..., k] - radius < 0, pos[..., k] + radius > SIZE
            pos[..., k] = np.where(low, radius, np.where(high, SIZE - radius, pos[..., k]))
            vel[..., k] = np.where(low | high, -vel[..., k], vel[..., k])

    def step(self, actions: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """One step of ``rows`` with ``actions`` (one per row, 0-4); returns bool
        ``(len(rows), B)``: the balls whose contact fires now (read before the move).
        """
        now = self._touching(rows)
        fired = now & ~self.touched[rows]
        self.touched[rows] = now
        vel = np.clip(self.agent_vel[rows] + self.dv * DIRECTIONS[actions], -self.vmax, self.vmax)
        apos = self.agent_pos[rows] + DT * vel
        self._bounce(apos, vel, self.agent_radius)
        self.agent_pos[rows], self.agent_vel[rows] = apos, vel
        pos = self.pos[rows] + DT * self.vel[rows]
        bvel = self.vel[rows]
        self._bounce(pos, bvel, self.radius)
        self.pos[rows], self.vel[rows] = pos, bvel
        return fired

    def features(self) -> np.ndarray:
        """float32 ``(n, 4 + 4B)``: the published observation of every copy."""
        n = self.n
        out = np.empty((n, self.feature_dim), dtype=np.float32)
        out[:, 0:2] = self.agent_pos / SIZE
        out[:, 2:4] = self.agent_vel / self.vmax
        rel_pos = (self.pos - self.agent_pos[:, None, :]) / SIZE
        rel_vel = (self.vel - self.agent_vel[:, None, :]) / (BALL_SPEED + self.vmax)
        out[:, 4:] = np.concatenate([rel_pos, rel_vel], axis=2).reshape(n, -1)
        return out

    def colour_masks(self, fired: np.ndarray) -> np.ndarray:
        """int64 ``(rows,)``: the fired colours as bit masks over :data:`COLOURS`."""
        bits = np.left_shift(1, self.colour_index)
        return np.bitwise_or.reduce(np.where(fired, bits, 0), axis=1).astype(np.int64)

    def snapshot(self) -> dict:
        return {k: getattr(self, k).copy() for k in ("agent_pos", "agent_vel", "pos", "vel", "touched")}

    def restore(self, snap: dict) -> None:
        for k, v in snap.items():
            getattr(self, k)[...] = v


def colour_labels(mask: int) -> tuple[str, ...]:
    """The colours of a bit mask over :data:`COLOURS`, in order."""
    return tuple(c for i, c in enumerate(COLOURS) if (mask >> i) & 1)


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
            _read_state(published_map("water world", map, state, "state", MAPS, EnvError) or state), 1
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
