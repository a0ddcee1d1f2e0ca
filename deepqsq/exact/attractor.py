"""Attractor strategies: a choice per state that leads towards a goal set.

Value iteration leaves many choices tied (in a probability-1 region every choice that
stays in the region has value 1). Which tied choice a policy takes decides whether it
reaches the goal in a few hundred steps or drifts for 10^15: a choice that moves
towards the goal only through an unlikely slip gives a chain whose linear system is
numerically meaningless and whose runs never get anywhere. This attractor picks, per
state, the first choice of a *most probable path* to the goal through allowed
choices (Dijkstra on ``-log p`` per transition), so every chosen choice reaches a
state strictly closer to the goal with positive probability (hence the goal is
reached with probability 1 inside a region the allowed choices never leave), and it
prefers likely moves over slips.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

_STEP = 1e-9
"""Added to every edge weight: keeps weights positive (sparse storage drops zeros)
and makes every step count, so ``dist`` strictly decreases along chosen choices."""


class ChoiceModel(Protocol):
    """The CSR tables the solvers read (an :class:`~deepqsq.exact.product.ExactProduct`
    or a Markov chain viewed as an MDP with one choice per state).
    """

    choice_ptr: np.ndarray
    tr_ptr: np.ndarray
    tr_dst: np.ndarray
    tr_prob: np.ndarray
    choice_state: np.ndarray
    tr_choice: np.ndarray

    @property
    def n_states(self) -> int: ...

    @property
    def n_choices(self) -> int: ...


@dataclass(frozen=True, eq=False)
class ChoiceTables:
    """A :class:`ChoiceModel` from its arrays (a Markov chain as one choice per state,
    the quotient of :mod:`deepqsq.exact.certify`).
    """

    choice_ptr: np.ndarray
    tr_ptr: np.ndarray
    tr_dst: np.ndarray
    tr_prob: np.ndarray
    choice_state: np.ndarray
    tr_choice: np.ndarray

    @classmethod
    def chain(cls, P) -> ChoiceTables:
        """A scipy CSR chain ``(n, n)`` as a model with one choice (its row) per state."""
        n = P.shape[0]
        tr_ptr = P.indptr.astype(np.int64)
        return cls(
            choice_ptr=np.arange(n + 1, dtype=np.int64),
            tr_ptr=tr_ptr,
            tr_dst=P.indices.astype(np.int64),
            tr_prob=np.asarray(P.data, dtype=np.float64),
            choice_state=np.arange(n, dtype=np.int64),
            tr_choice=np.repeat(np.arange(n, dtype=np.int64), np.diff(tr_ptr)),
        )

    @property
    def n_states(self) -> int:
        return len(self.choice_ptr) - 1

    @property
    def n_choices(self) -> int:
        return len(self.tr_ptr) - 1


def attractor(
    p: ChoiceModel,
    allowed: np.ndarray,
    goal: np.ndarray,
    todo: np.ndarray,
    policy: np.ndarray | None = None,
) -> np.ndarray:
    """A choice per ``todo`` state towards ``goal`` through ``allowed`` choices.

    Args:
        p: The model.
        allowed: bool ``(n_choices,)``.
        goal: bool ``(n_states,)``.
        todo: bool ``(n_states,)``: the states that need a choice (``goal`` states
            keep ``policy``).
        policy: int64 ``(n_states,)`` to start from (default all -1).

    Returns:
        int64 ``(n_states,)``: choice indices; -1 where ``goal`` cannot be reached
        through allowed choices (and ``policy``'s entry elsewhere).

    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    n = p.n_states
    out = np.full(n, -1, dtype=np.int64) if policy is None else policy.copy()
    goals = np.flatnonzero(goal)
    if not len(goals):
        return out
    cs, tc = p.choice_state, p.tr_choice
    t = np.flatnonzero(allowed[tc] & todo[cs[tc]] & ~goal[cs[tc]] & (p.tr_prob > 0))
    if not len(t):
        return out
    src, dst = cs[tc[t]], p.tr_dst[t]
    w = -np.log(np.minimum(p.tr_prob[t], 1.0)) + _STEP
    # One edge per (src, dst) pair, the lightest: sparse construction would sum duplicates.
    order = np.lexsort((w, dst, src))
    src, dst, w, t = src[order], dst[order], w[order], t[order]
    first = np.ones(len(src), dtype=bool)
    first[1:] = (src[1:] != src[:-1]) | (dst[1:] != dst[:-1])
    src, dst, w = src[first], dst[first], w[first]
    # Reverse graph: distances to the goal are distances from it.
    graph = sp.csr_matrix((w, (dst, src)), shape=(n, n))
    _, pred, _ = dijkstra(graph, directed=True, indices=goals, return_predecessors=True, min_only=True)
    step = todo & ~goal & (pred >= 0)
    x = np.flatnonzero(step)
    if not len(x):
        return out
    # The choice of x with the most probable transition into pred[x].
    t_all = np.flatnonzero(allowed[tc] & step[cs[tc]])
    t_all = t_all[p.tr_dst[t_all] == pred[cs[tc[t_all]]]]
    owner = cs[tc[t_all]]
    order = np.lexsort((-p.tr_prob[t_all], owner))
    owner, t_all = owner[order], t_all[order]
    keep = np.ones(len(owner), dtype=bool)
    keep[1:] = owner[1:] != owner[:-1]
    out[owner[keep]] = tc[t_all[keep]]
    return out
