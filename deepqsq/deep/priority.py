"""Prioritized experience replay (proportional variant; Schaul et al., 2016).

With ``dqn.prioritized`` the replay buffer draws transition ``i`` with probability

    P(i) = p_i^alpha / sum_k p_k^alpha,    p_i = |delta_i| + eps,

``delta_i`` the transition's latest Double DQN error ``y - Q(x, u)`` (the bounded
target of :mod:`deepqsq.deep.dqn`); a new transition gets the largest priority seen so
far, so it is replayed at least once soon. Each drawn transition's loss is weighted by
the importance-sampling correction

    w_i = (N * P(i))^(-beta) / max_j w_j,

the max over the minibatch (so weights only scale updates down), ``N`` the transitions
held; ``beta`` goes linearly from ``dqn.priority_beta`` to 1 over
``dqn.priority_beta_steps`` environment steps. Draws are stratified (one uniform draw in
each of ``B`` equal slices of the total priority) and use the run's own generator, so a
run repeats bit for bit and resumes exactly. The priorities are a numpy array beside the
ring buffer and the draw a cumulative sum and a binary search (linear in the buffer per
minibatch; a few hundredths of the update's cost at 200,000 transitions). torchrl's
``PrioritizedSampler`` keeps a sum tree but draws from a generator of its own (or
numpy's global one), which the run's checkpoint does not hold.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-6
"""Added to ``|delta|`` so that no held transition has probability 0."""


class Priorities:
    """The replay priorities ``p_i^alpha`` of a ring buffer's slots.

    Args:
        capacity: Slots of the ring buffer.
        alpha: The exponent ``alpha`` (``dqn.priority_alpha``; 0 is uniform).

    """

    def __init__(self, capacity: int, alpha: float) -> None:
        self.alpha = float(alpha)
        self.p = np.zeros(int(capacity), dtype=np.float64)
        self.max_p = 1.0
        """The largest ``p^alpha`` seen; what new transitions get."""

    def added(self, slots: np.ndarray) -> None:
        """New transitions in ``slots``: the largest priority so far."""
        self.p[slots] = self.max_p

    def draw(self, size: int, batch_size: int, beta: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Slots of a minibatch and their importance weights.

        Args:
            size: Slots held (the first ``size``).
            batch_size: Transitions drawn.
            beta: The importance-sampling exponent.
            rng: The run's generator.

        Returns:
            int64 ``(B,)`` slots and float32 ``(B,)`` weights (max 1).

        """
        cum = np.cumsum(self.p[:size])
        total = cum[-1]
        mass = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        slots = np.minimum(np.searchsorted(cum, mass, side="right"), size - 1)
        w = (size * self.p[slots] / total) ** (-beta)
        return slots.astype(np.int64), (w / w.max()).astype(np.float32)

    def update(self, slots: np.ndarray, td_error: np.ndarray) -> None:
        """New priorities ``(|delta| + eps)^alpha`` of the transitions in ``slots``."""
        p = (np.abs(np.asarray(td_error, dtype=np.float64)) + EPS) ** self.alpha
        self.p[slots] = p
        if len(p):
            self.max_p = max(self.max_p, float(p.max()))

    def state_dict(self, size: int) -> dict:
        return {"p": self.p[:size].copy(), "max_p": self.max_p}

    def load_state_dict(self, d: dict) -> None:
        self.p[: len(d["p"])] = d["p"]
        self.max_p = d["max_p"]
