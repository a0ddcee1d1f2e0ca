"""Exploration schedules: the parameter (ε or temperature) per episode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Schedule:
    """A per-episode schedule.

    Attributes:
        kind: ``inverse`` (``start / episode``, Algorithm 1's ``ε = 1/episode`` for
            ``start = 1``), ``constant`` (``start``), ``linear`` or ``exponential``
            (from ``start`` at episode 1 to ``end`` at episode ``decay_episodes``,
            then ``end``).
        start, end: The values at the ends.
        decay_episodes: Length of the decay.

    """

    kind: str = "inverse"
    start: float = 1.0
    end: float = 0.01
    decay_episodes: int = 1

    def __call__(self, episode: int) -> float:
        """The value for ``episode`` (counted from 1)."""
        if self.kind == "inverse":
            return self.start / max(episode, 1)
        if self.kind == "constant":
            return self.start
        frac = min(max(episode - 1, 0) / max(self.decay_episodes - 1, 1), 1.0)
        if self.kind == "linear":
            return self.start + frac * (self.end - self.start)
        if self.kind == "exponential":
            return self.start * (self.end / self.start) ** frac
        raise ValueError(f"unknown schedule {self.kind!r}")


def copy_ladder(n: int, spread: float) -> np.ndarray:
    """Per-copy factors on the scheduled ε (``explore.copy_spread``): geometric from
    ``spread`` for copy 0 to ``1 / spread`` for copy ``n - 1``, so copy ``i`` explores with
    ``ε · spread^(1 - 2i / (n - 1))`` (capped at 1 by the caller); the schedule's ε is their
    geometric mean. One copy: factor 1.
    """
    if n == 1:
        return np.ones(1)
    return float(spread) ** (1.0 - 2.0 * np.arange(n) / (n - 1))
