"""The navigation world stepped as arrays: deep mode's batched copies of
:class:`envs.nav.env.ContinuousNavEnv` (a :class:`deepqsq.product.batch_env.BatchEnv`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from deepqsq.product.batch_env import LabelMaskRows, label_mask_tables


class NavBatchEnv(LabelMaskRows):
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
        self.letter_of, self.unsafe_of = label_mask_tables(world.label_names, aps, unsafe)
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

    def moves_since(self, before: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The displacement of each row since the snapshot ``before`` (classes are zero)."""
        return (self.pos[rows] - before["pos"][rows]).astype(np.float32), np.zeros(len(rows), np.int64)

    def place(self, features: np.ndarray) -> None:
        """Put the rows at the positions ``features`` (their observations), for scoring."""
        self.pos[...] = features
        self._mask[...] = self.world.label_mask(self.pos)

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
