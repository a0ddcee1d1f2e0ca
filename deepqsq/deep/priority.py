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
run repeats bit for bit and resumes exactly. The priorities live in a sum tree (a numpy
array, each node the sum of its two children, the slots' ``p^alpha`` at the leaves): a
draw or an update of ``B`` slots costs ``B log2(capacity)`` vectorised steps. torchrl's
``PrioritizedSampler`` draws from a generator of its own (or numpy's global one), which
the run's checkpoint does not hold, and its C++ sum tree does not load with the torch
this project pins (an undefined symbol of ``torchrl._torchrl``).
"""

from __future__ import annotations

import numpy as np

EPS = 1e-6
"""Added to ``|delta|`` so that no held transition has probability 0."""


class Priorities:
    """The replay priorities ``p_i^alpha`` of a ring buffer's slots, in a sum tree.

    Args:
        capacity: Slots of the ring buffer.
        alpha: The exponent ``alpha`` (``dqn.priority_alpha``).

    """

    def __init__(self, capacity: int, alpha: float) -> None:
        self.alpha = float(alpha)
        self.capacity = int(capacity)
        self.depth = max(1, int(np.ceil(np.log2(self.capacity))))
        self.leaves = 1 << self.depth
        self.tree = np.zeros(2 * self.leaves, dtype=np.float64)
        self.max_p = 1.0
        """The largest ``p^alpha`` seen, and at least 1 (the priority of the first
        transitions); what new transitions get."""

    @property
    def p(self) -> np.ndarray:
        """``(capacity,)`` view of the slots' ``p^alpha`` (read only)."""
        view = self.tree[self.leaves : self.leaves + self.capacity]
        view.flags.writeable = False
        return view

    def _set(self, slots: np.ndarray, values: np.ndarray) -> None:
        """Write leaves (a repeated slot keeps its last value) and re-add their ancestors
        (a node listed twice gets the same sum twice).
        """
        slots = np.asarray(slots, dtype=np.int64)
        if not len(slots):
            return
        last = len(slots) - 1 - np.unique(slots[::-1], return_index=True)[1]
        node = slots[last] + self.leaves
        self.tree[node] = np.asarray(values, dtype=np.float64)[last]
        for _ in range(self.depth):
            node >>= 1
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1]

    def added(self, slots: np.ndarray) -> None:
        """New transitions in ``slots``: the largest priority so far."""
        self._set(slots, np.full(len(slots), self.max_p))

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
        if batch_size == 0:  # the elite share took the whole minibatch
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.float32)
        total = self.tree[1]
        mass = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        node = np.ones(batch_size, dtype=np.int64)
        for _ in range(self.depth):
            left = 2 * node
            right = mass >= self.tree[left]
            mass = np.where(right, mass - self.tree[left], mass)
            node = left + right
        # a rounding step past the last held slot lands on an empty leaf: the last held
        # slot instead (every held slot's priority is positive)
        slots = np.minimum(node - self.leaves, size - 1)
        p = self.tree[slots + self.leaves]
        w = (size * p / total) ** (-beta)
        return slots, (w / w.max()).astype(np.float32)

    def update(self, slots: np.ndarray, td_error: np.ndarray) -> None:
        """New priorities ``(|delta| + eps)^alpha`` of the transitions in ``slots``."""
        p = (np.abs(np.asarray(td_error, dtype=np.float64)) + EPS) ** self.alpha
        self._set(slots, p)
        if len(p):
            self.max_p = max(self.max_p, float(p.max()))

    def state_dict(self, size: int) -> dict:
        return {"p": self.p[:size].copy(), "max_p": self.max_p}

    def load_state_dict(self, d: dict) -> None:
        self._set(np.arange(len(d["p"])), d["p"])
        self.max_p = d["max_p"]
