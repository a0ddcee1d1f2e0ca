"""``deepqsq/ContinuousNav-v0``: the navigation world as a gymnasium env (and vector env).

Keyword arguments: ``headings`` (4, 8, 16, 32), ``step``, ``sigma``, ``regions``
(list of ``{"label": ..., "circle": [x, y, r]}`` or ``{"label": ..., "polygon":
[[x, y], ...]}``), ``start`` (``[x, y]``, or None for random starts outside unsafe
regions). Observation: the position, ``Box(0, 1, (2,), float32)``. Reward 0, never
terminated (truncate with ``TimeLimit`` / ``max_episode_steps``). ``info``: ``labels``,
``label_mask``. No exact model: satisfaction is estimated by Monte Carlo.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.nav.world import DEFAULT_REGIONS, NavWorld


class ContinuousNavEnv(gym.Env):
    """A point robot in the unit square with labelled regions (single run).

    Implements the deepqsq environment contract (:mod:`deepqsq.contract`): no exact
    model, no grid, array copies for deep mode (:class:`envs.nav.batch.NavBatchEnv`).
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 10}
    default_formula: str | None = "GF goal1 & GF goal2 & G !unsafe"
    label_noise: float = 0.0

    def exact_model(self):
        """None: the world is continuous (satisfaction is estimated by Monte Carlo)."""
        return None

    def grid_geometry(self):
        """None: not a grid."""
        return None

    def batched(self, aps, unsafe, n: int):
        """``n`` copies of the world stepped as arrays."""
        from envs.nav.batch import NavBatchEnv

        return NavBatchEnv(self.world, aps, unsafe, n)

    def __init__(self, headings=8, step=0.04, sigma=0.01, regions=DEFAULT_REGIONS, start=(0.1, 0.1), render_mode=None):
        self.world = NavWorld(headings=headings, step=step, sigma=sigma, regions=regions, start=start)
        self.label_names = self.world.label_names
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(headings)
        self.render_mode = render_mode
        self.pos = np.zeros(2)

    def _info(self) -> dict[str, Any]:
        mask = int(self.world.label_mask(self.pos[None])[0])
        return {"labels": self.world.labels(mask), "label_mask": mask}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("position")
        self.pos = (
            np.asarray(start, dtype=float) if start is not None else self.world.sample_start(self.np_random, 1)[0]
        )
        return self.pos.astype(np.float32), self._info()

    def step(self, action):
        a = int(action)
        if not 0 <= a < self.world.headings:
            raise ValueError(f"action {action!r} is outside Discrete({self.world.headings})")
        noise = self.np_random.standard_normal(2)
        self.pos = self.world.move(self.pos[None], np.array([a]), noise[None])[0]
        return self.pos.astype(np.float32), 0.0, False, False, self._info()

    def render(self):
        if self.render_mode == "ansi":
            return f"position ({self.pos[0]:.3f}, {self.pos[1]:.3f}) labels {self._info()['labels']}\n"
        return None


class ContinuousNavVectorEnv(VectorEnv):
    """The native vector version (next-step autoreset, ``max_episode_steps`` truncation)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs=1,
        max_episode_steps=None,
        headings=8,
        step=0.04,
        sigma=0.01,
        regions=DEFAULT_REGIONS,
        start=(0.1, 0.1),
        render_mode=None,
    ):
        self.world = NavWorld(headings=headings, step=step, sigma=sigma, regions=regions, start=start)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = gym.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32)
        self.single_action_space = gym.spaces.Discrete(headings)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._rng = np.random.default_rng()
        self.pos = np.zeros((self.num_envs, 2))
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.pos = self.world.sample_start(self._rng, self.num_envs)
        self._elapsed[:] = 0
        self._needs_reset[:] = False
        return self.pos.astype(np.float32), {"label_mask": self.world.label_mask(self.pos)}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        noise = self._rng.standard_normal((self.num_envs, 2))
        moved = self.world.move(self.pos, actions, noise)
        resetting = self._needs_reset
        if resetting.any():
            moved[resetting] = self.world.sample_start(self._rng, int(resetting.sum()))
        self.pos = moved
        self._elapsed = np.where(resetting, 0, self._elapsed + 1)
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = ~resetting & (self._elapsed >= self.max_episode_steps)
        self._needs_reset = truncated.copy()
        info = {"label_mask": self.world.label_mask(self.pos)}
        return (
            self.pos.astype(np.float32),
            np.zeros(self.num_envs),
            np.zeros(self.num_envs, dtype=bool),
            truncated,
            info,
        )
