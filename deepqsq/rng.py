"""Independent, reproducible random streams for batches.

Each run (or sub-environment) owns a ``numpy.random.Generator``. Drawing one number
per stream per step with a Python loop would dominate a batched step, so each stream
pre-draws a block of uniforms; a batched draw is then one fancy-indexed read. Because
``Generator.random(n)`` yields the same numbers as ``n`` calls of ``random()``, stream
``i`` produces exactly the sequence a lone generator with the same seed would: a run
gives the same result alone or inside a batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def make_generator(seed: int | None) -> np.random.Generator:
    """The generator gymnasium's ``reset(seed=...)`` would create for ``seed``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))


class UniformStreams:
    """``n`` independent streams of uniforms in ``[0, 1)``.

    Args:
        seeds: One seed (or generator) per stream.
        block: Numbers pre-drawn per stream at a time.

    """

    def __init__(self, seeds: Sequence[int | None | np.random.Generator], block: int = 4096) -> None:
        self.generators = [s if isinstance(s, np.random.Generator) else make_generator(s) for s in seeds]
        self.n = len(self.generators)
        self.block = int(block)
        self._buf = np.empty((self.n, self.block))
        self._ptr = np.zeros(self.n, dtype=np.int64)
        self._rows = np.arange(self.n)
        for i in range(self.n):
            self._refill(i)

    def _refill(self, i: int) -> None:
        self._buf[i] = self.generators[i].random(self.block)
        self._ptr[i] = 0

    def reseed(self, i: int, seed: int | None | np.random.Generator) -> None:
        """Restart stream ``i`` from a new seed."""
        self.generators[i] = seed if isinstance(seed, np.random.Generator) else make_generator(seed)
        self._refill(i)

    def draw(self, mask: np.ndarray | None = None) -> np.ndarray:
        """One uniform per stream; only streams in ``mask`` (bool) advance.

        Entries of streams outside ``mask`` are returned too but not consumed.
        """
        out = self._buf[self._rows, self._ptr]
        if mask is None:
            self._ptr += 1
        else:
            self._ptr += np.asarray(mask, dtype=np.int64)
        full = np.flatnonzero(self._ptr >= self.block)
        for i in full:
            self._refill(int(i))
        return out

    def draw_rows(self, rows: np.ndarray) -> np.ndarray:
        """One uniform from each stream in ``rows`` (int), in that order; only those advance."""
        mask = np.zeros(self.n, dtype=bool)
        mask[rows] = True
        return self.draw(mask)[rows]


def uniforms(rng: np.random.Generator | UniformStreams, rows: np.ndarray) -> np.ndarray:
    """One uniform per row in ``rows``: from the row's own stream (:class:`UniformStreams`,
    a stream per run, as a single gymnasium environment seeded alike draws them) or
    from one shared generator.
    """
    if isinstance(rng, UniformStreams):
        return rng.draw_rows(np.asarray(rows, dtype=np.int64))
    return rng.random(len(rows))
