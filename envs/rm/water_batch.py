"""The Water world stepped as arrays: deep mode's batched copies
(:class:`WaterBatchEnv`, a :class:`deepqsq.product.batch_env.BatchEnv`) and the native
gymnasium vector env (:class:`WaterWorldVectorEnv`, ``gymnasium.make_vec``).

Both step :class:`envs.rm.water_physics.WaterArrays`, the physics the single env steps, so a
copy here and a single env given the same actions see the same states and events
(``tests/test_water_world.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deepqsq.errors import EnvError
from deepqsq.product.batch_env import LabelMaskRows, label_mask_tables
from envs.rm import published_map
from envs.rm.water_maps import MAPS
from envs.rm.water_physics import COLOURS, WaterArrays, read_state


class WaterBatchEnv(LabelMaskRows):
    """Copies of the Water world; the events of the last step are the letters.

    Args:
        world: The :class:`~envs.rm.water_physics.WaterArrays` of the copies.
        aps: The task's propositions; unsafe: its unsafe labels.

    """

    kind = "water"

    def __init__(self, world: WaterArrays, aps: Sequence[str], unsafe: Sequence[str]) -> None:
        self.world = world
        self.n = world.n
        self.n_actions = 5
        self.feature_dim = world.feature_dim
        self._aps, self._unsafe_labels = tuple(aps), tuple(unsafe)
        self.letter_of, self.unsafe_of = label_mask_tables(COLOURS, aps, unsafe)
        self._mask = np.zeros(self.n, dtype=np.int64)
        self._available = np.ones((self.n, self.n_actions), dtype=bool)

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        """Start ``rows`` from the map's state (deterministic: ``rng`` is not drawn)."""
        self.world.reset(rows)
        self._mask[rows] = 0

    def step(self, actions: np.ndarray, rows: np.ndarray, rng: np.random.Generator) -> None:
        if len(rows):
            self._mask[rows] = self.world.colour_masks(self.world.step(actions[rows], rows))

    def features(self) -> np.ndarray:
        return self.world.features()

    def resized(self, n: int) -> WaterBatchEnv:
        """``n`` fresh copies of the same map."""
        return WaterBatchEnv(self.world.resized(n), self._aps, self._unsafe_labels)

    def snapshot(self) -> dict:
        return {"world": self.world.snapshot(), "mask": self._mask.copy()}

    def restore(self, snap: dict) -> None:
        self.world.restore(snap["world"])
        self._mask[...] = snap["mask"]


class WaterWorldVectorEnv(VectorEnv):
    """The native vector version (next-step autoreset, ``max_episode_steps``
    truncation); ``info["label_mask"]``: each copy's fired colours as bits over
    ``a`` ... ``f``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, map=None, state: Any = None, **_):
        s = read_state(published_map("water world", map, state, "state", MAPS, EnvError) or state)
        self.world = WaterArrays(s, int(num_envs))
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = gym.spaces.Box(-2.0, 2.0, shape=(self.world.feature_dim,), dtype=np.float32)
        self.single_action_space = gym.spaces.Discrete(5)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        self.world.reset(np.arange(self.num_envs))
        self._elapsed[:] = 0
        self._needs_reset[:] = False
        return self.world.features(), {"label_mask": np.zeros(self.num_envs, dtype=np.int64)}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        if not np.all((actions >= 0) & (actions < 5)):
            raise ValueError(f"actions {actions.tolist()} are not all in 0-4")
        resetting = self._needs_reset
        moving = np.flatnonzero(~resetting)
        mask = np.zeros(self.num_envs, dtype=np.int64)
        mask[moving] = self.world.colour_masks(self.world.step(actions[moving], moving))
        if resetting.any():
            self.world.reset(np.flatnonzero(resetting))
        self._elapsed = np.where(resetting, 0, self._elapsed + 1)
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = ~resetting & (self._elapsed >= self.max_episode_steps)
        self._needs_reset = truncated.copy()
        zeros = np.zeros(self.num_envs)
        return self.world.features(), zeros, np.zeros(self.num_envs, dtype=bool), truncated, {"label_mask": mask}
