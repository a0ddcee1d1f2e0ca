"""The embedded LDGBA (E-LDGBA, Definition 2) with its frontier update (Eq. 9), as tables.

An E-LDGBA state is a pair ``(q, T)``: an LDGBA state and the *frontier* ``T``, the
accepting sets not yet visited in the current round, stored as a bit mask (bit ``j``
stands for ``F_{j+1}``). We store the frontier *after* the update for the state just
entered; whether a transition is accepting is a property of the transition, computed
from the frontier before the update (NOTES section 2.3):

* on entering ``q'``, every ``F_j`` in ``T`` that contains ``q'`` is removed;
* the transition is *accepting* (reward ``1 - r_F``, Eq. 11) iff it removed a set;
* if ``T`` becomes empty the round is complete (``B = True``) and ``T`` is reset to
  ``F`` minus the sets containing ``q'`` (so visiting ``F_1`` then ``F_2`` leaves
  ``{F_1}``); if that is empty too (``q'`` lies in every set, e.g. ``f = 1``), to ``F``;
* ε-moves change ``q`` only: ``T`` stays, nothing is earned;
* all sink states share the full frontier (they are equivalent).

The reachable pairs are enumerated once and numbered, so a product step is one
lookup in ``next`` and a frontier never has to be manipulated on the hot path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from deepqsq.automata.ldgba import LDGBA


def frontier_update(frontier: int, sets: int, full: int) -> tuple[int, bool, bool]:
    """Eq. 9 as resolved in NOTES section 2.3, on bit masks.

    Args:
        frontier: ``T`` before the step (bit ``j`` = ``F_{j+1}`` not yet visited).
        sets: The accepting sets that contain the state entered.
        full: The mask of all sets, ``F``.

    Returns:
        ``(T', accepting, round_completed)``.

    """
    accepting = (frontier & sets) != 0
    new = frontier & ~sets
    completed = new == 0
    if completed:
        new = full & ~sets
        if new == 0:
            new = full
    return new, accepting, completed


@dataclass(frozen=True, eq=False)
class ELDGBA:
    """Reachable E-LDGBA states ``(q, T)`` with their transition tables.

    Attributes:
        ldgba: The underlying LDGBA.
        q: int32 ``(n,)``: the LDGBA state of each E-LDGBA state.
        frontier: int64 ``(n,)``: its frontier ``T`` as a bit mask over the sets.
        next: int32 ``(n, n_letters)``: successor on each letter.
        accepting: bool ``(n, n_letters)``: the transition removes a set from ``T``
            (the product state entered is in ``F_U^P``, Eq. 11-12).
        round: bool ``(n, n_letters)``: the transition completes a round (``B``).
        eps_next: int32 ``(n, n_eps)``: ε-successor, -1 where unavailable.
        initial: ``(q0, F)``, the state before the first label is read.

    """

    ldgba: LDGBA
    q: np.ndarray
    frontier: np.ndarray
    next: np.ndarray
    accepting: np.ndarray
    round: np.ndarray
    eps_next: np.ndarray
    initial: int

    @classmethod
    def from_ldgba(cls, ldgba: LDGBA, minimize: bool = True) -> ELDGBA:
        """Enumerate the reachable ``(q, T)`` pairs from ``(q0, F)``.

        Args:
            ldgba: The automaton.
            minimize: Merge pairs with the same frontier that behave identically
                (same rewards, rounds, sinks and ε-moves on every future), such as
                the copies ``(q, m)`` of one state that differ only in the marks they
                were entered with. The product keeps its values and shrinks.

        """
        f = ldgba.n_sets
        full = (1 << f) - 1
        set_mask = ldgba.set_mask()
        sink = ldgba.sink
        n_letters = ldgba.n_letters
        index: dict[tuple[int, int], int] = {}
        pairs: list[tuple[int, int]] = []

        def add(q: int, t: int) -> int:
            if sink[q]:
                t = full
            key = (q, t)
            i = index.get(key)
            if i is None:
                i = index[key] = len(pairs)
                pairs.append(key)
            return i

        add(ldgba.initial, full)
        rows_next, rows_acc, rows_round, rows_eps = [], [], [], []
        i = 0
        while i < len(pairs):
            q, t = pairs[i]
            nxt, acc, done = [], [], []
            for letter in range(n_letters):
                q2 = int(ldgba.delta[q, letter])
                t2, a, r = frontier_update(t, int(set_mask[q2]), full)
                nxt.append(add(q2, t2))
                acc.append(a)
                done.append(r)
            rows_next.append(nxt)
            rows_acc.append(acc)
            rows_round.append(done)
            rows_eps.append([-1 if e < 0 else add(int(e), t) for e in ldgba.eps[q]])
            i += 1
        n = len(pairs)
        q_arr = np.array([p[0] for p in pairs], dtype=np.int32)
        t_arr = np.array([p[1] for p in pairs], dtype=np.int64)
        arrays = dict(
            q=q_arr,
            frontier=t_arr,
            next=np.array(rows_next, dtype=np.int32).reshape(n, n_letters),
            accepting=np.array(rows_acc, dtype=bool).reshape(n, n_letters),
            round=np.array(rows_round, dtype=bool).reshape(n, n_letters),
            eps_next=np.array(rows_eps, dtype=np.int32).reshape(n, ldgba.n_eps),
        )
        if minimize:
            kind = ldgba.sink[q_arr].astype(np.int64) + ldgba.violation[q_arr]
            arrays = _quotient(arrays, kind)
        for a in arrays.values():
            a.setflags(write=False)
        return cls(ldgba=ldgba, initial=0, **arrays)

    @property
    def n_states(self) -> int:
        """Number of reachable ``(q, T)`` pairs."""
        return int(self.q.shape[0])

    @property
    def n_eps(self) -> int:
        """Number of ε-actions."""
        return self.ldgba.n_eps

    @property
    def n_sets(self) -> int:
        """``f``."""
        return self.ldgba.n_sets

    @cached_property
    def sink(self) -> np.ndarray:
        """bool ``(n,)``: the LDGBA state is a rejecting sink."""
        return self.ldgba.sink[self.q]

    @cached_property
    def violation(self) -> np.ndarray:
        """bool ``(n,)``: the LDGBA state is the violation sink."""
        return self.ldgba.violation[self.q]

    @cached_property
    def frontier_bits(self) -> np.ndarray:
        """int8 ``(n, f)``: the frontier as 0/1 per accepting set."""
        j = np.arange(self.n_sets)
        return ((self.frontier[:, None] >> j) & 1).astype(np.int8)

    @cached_property
    def eps_available(self) -> np.ndarray:
        """bool ``(n, n_eps)``: which ε-actions exist in each state."""
        return self.eps_next >= 0

    def start(self, letter: int) -> int:
        """The state after reading the first label ``L(s_0)`` from ``(q0, F)``."""
        return int(self.next[self.initial, letter])

    def name(self, e: int) -> str:
        """``q`` name and frontier, e.g. ``D:0{1}|T={F1}``."""
        sets = [f"F{j + 1}" for j in range(self.n_sets) if (int(self.frontier[e]) >> j) & 1]
        return f"{self.ldgba.state_names[int(self.q[e])]}|T={{{','.join(sets)}}}"


def _quotient(arrays: dict[str, np.ndarray], kind: np.ndarray) -> dict[str, np.ndarray]:
    """Merge bisimilar states (partition refinement); state 0 stays the initial one.

    ``kind`` (0 live, 1 reject, 2 violation) and the frontier are kept apart from the
    start, so a merged state still has one frontier and one sink kind.
    """
    nxt, eps = arrays["next"], arrays["eps_next"]
    n = nxt.shape[0]
    base = np.column_stack([arrays["frontier"], kind, eps >= 0]).astype(np.int64)
    _, blocks = np.unique(base, axis=0, return_inverse=True)
    blocks = blocks.ravel()
    count = int(blocks.max()) + 1
    while True:
        eps_blocks = np.where(eps >= 0, blocks[np.maximum(eps, 0)], -1)
        sig = np.column_stack([blocks, blocks[nxt], arrays["accepting"], arrays["round"], eps_blocks]).astype(np.int64)
        _, new = np.unique(sig, axis=0, return_inverse=True)
        new = new.ravel()
        new_count = int(new.max()) + 1
        blocks = new
        if new_count == count:
            break
        count = new_count
    # Number blocks by first appearance so that the initial state stays 0.
    first = np.full(count, n, dtype=np.int64)
    np.minimum.at(first, blocks, np.arange(n))
    order = np.argsort(first)
    rank = np.empty(count, dtype=np.int64)
    rank[order] = np.arange(count)
    reps = first[order]
    out = {
        "q": arrays["q"][reps],
        "frontier": arrays["frontier"][reps],
        "next": rank[blocks[nxt[reps]]].astype(np.int32),
        "accepting": arrays["accepting"][reps],
        "round": arrays["round"][reps],
        "eps_next": np.where(eps[reps] >= 0, rank[blocks[np.maximum(eps[reps], 0)]], -1).astype(np.int32),
    }
    return out
