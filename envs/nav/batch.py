"""The navigation world stepped as arrays: deep mode's batched copies of
:class:`envs.nav.env.ContinuousNavEnv` (a :class:`deepqsq.product.batch_env.BatchEnv`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class NavBatchEnv:
    """Copies of the continuous navigation world; states are positions.

    Args:
        world: The :class:`envs.nav.world.NavWorld`.
        aps: The task's propositions; unsafe: its unsafe labels; n: number of copies.

    """

    kind = "continuous"

    def __init__(self, world, aps: Sequence[str], unsafe: Sequence[str], n: int) -> None:
        self.world = world
        self.n = int(n)
        self.n_actions = world.headings
        self.feature_dim = 2
        names = world.label_names
        # Map the world's label masks to task letters and unsafe flags, once.
        size = 1 << len(names)
        self.letter_of = np.zeros(size, dtype=np.int64)
        self.unsafe_of = np.zeros(size, dtype=bool)
        for m in range(size):
            labels = {p for i, p in enumerate(names) if (m >> i) & 1}
            self.letter_of[m] = sum(1 << i for i, p in enumerate(aps) if p in labels)
            self.unsafe_of[m] = bool(labels & set(unsafe))
        self.pos = np.zeros((self.n, 2))
        self._mask = np.zeros(self.n, dtype=np.int64)
        self._available = np.ones((self.n, self.n_actions), dtype=bool)

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        self.pos[rows] = self.world.sample_start(rng, len(rows))
        self._mask[rows] = self.world.label_mask(self.pos[rows])

    def step(self, actions: np.ndarray, rows: np.ndarray, rng: np.random.Generator) -> None:
        noise = rng.standard_normal((len(rows), 2))
        self.pos[rows] = self.world.move(self.pos[rows], actions[rows], noise)
        self._mask[rows] = self.world.label_mask(self.pos[rows])

    def features(self) -> np.ndarray:
        return self.pos.astype(np.float32)

    def letters(self) -> np.ndarray:
        return self.letter_of[self._mask]

    def available(self) -> np.ndarray:
        return self._available

    def unsafe(self) -> np.ndarray:
        return self.unsafe_of[self._mask]

    def truncated(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def unsafe_at(self, pos: np.ndarray) -> np.ndarray:
        """bool: positions that are unsafe (for Monte Carlo checks)."""
        return self.unsafe_of[self.world.label_mask(pos)]

    def resized(self, n: int) -> NavBatchEnv:
        """A fresh copy with ``n`` rows."""
        clone = NavBatchEnv.__new__(NavBatchEnv)
        clone.__dict__.update(self.__dict__)
        clone.n = int(n)
        clone.pos = np.zeros((clone.n, 2))
        clone._mask = np.zeros(clone.n, dtype=np.int64)
        clone._available = np.ones((clone.n, self.n_actions), dtype=bool)
        return clone

    def snapshot(self) -> dict:
        return {"pos": self.pos.copy(), "mask": self._mask.copy()}

    def restore(self, snap: dict) -> None:
        self.pos[...] = snap["pos"]
        self._mask[...] = snap["mask"]
