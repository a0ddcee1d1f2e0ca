"""The embedded LDGBA (E-LDGBA, Definition 2) with its frontier update (Eq. 9), as tables.

An E-LDGBA state is a pair ``(q, T)``: an LDGBA state and the *frontier* ``T``, the
accepting sets not yet visited in the current round, stored as a bit mask (bit ``j``
stands for ``F_{j+1}``). We store the frontier *after* the update for the state just
entered; whether a transition is accepting is a property of the transition, computed
from the frontier before the update (docs/paper.md R3):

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


def frontier_update(frontier, sets, full: int):
    """Eq. 9 as resolved in docs/paper.md R3, on bit masks (ints or int arrays).

    Args:
        frontier: ``T`` before the step (bit ``j`` = ``F_{j+1}`` not yet visited).
        sets: The accepting sets that contain the state entered.
        full: The mask of all sets, ``F``.

    Returns:
        ``(T', accepting, round_completed)``, broadcast like the arguments.

    """
    t = np.asarray(frontier, dtype=np.int64)
    m = np.asarray(sets, dtype=np.int64)
    accepting = (t & m) != 0
    new = t & ~m
    completed = new == 0
    new = np.where(completed, full & ~m, new)
    new = np.where(new == 0, full, new)
    if new.ndim == 0:
        return int(new), bool(accepting), bool(completed)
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
    def from_ldgba(cls, ldgba: LDGBA, minimize: bool = True, max_states: int | None = None) -> ELDGBA:
        """Enumerate the reachable ``(q, T)`` pairs from ``(q0, F)``.

        Args:
            ldgba: The automaton.
            minimize: Merge pairs with the same frontier that behave identically
                (same rewards, rounds, sinks and ε-moves on every future), such as
                the copies ``(q, m)`` of one state that differ only in the marks they
                were entered with. The product keeps its values and shrinks.
            max_states: Largest number of pairs enumerated (default
                :data:`~deepqsq.automata.construct.MAX_AUTOMATON_STATES`).

        Raises:
            FormulaError: Past ``max_states`` pairs.

        """
        from deepqsq.automata.construct import MAX_AUTOMATON_STATES

        limit = MAX_AUTOMATON_STATES if max_states is None else max_states
        f = ldgba.n_sets
        full = (1 << f) - 1
        width = 1 << f
        set_mask = ldgba.set_mask()
        sink = ldgba.sink
        # LDGBA states with the same successors (letters and ε) are interchangeable
        # here: only the marks of the state *entered* matter, and they are read from
        # the successor itself. Key the pairs by (class, T) to avoid enumerating the
        # copies (q, m) of a state separately.
        rows = np.concatenate([ldgba.delta, ldgba.eps], axis=1)
        _, first, cls_of = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        cls_of = cls_of.ravel().astype(np.int64)
        rep = first.astype(np.int64)

        def codes(q: np.ndarray, t: np.ndarray) -> np.ndarray:
            return cls_of[q] * width + np.where(sink[q], full, t)

        index: dict[int, int] = {}
        order: list[int] = []

        def register(new_codes: np.ndarray) -> np.ndarray:
            fresh = [int(c) for c in np.unique(new_codes) if int(c) not in index]
            for c in fresh:
                index[c] = len(order)
                order.append(c)
            return np.array(fresh, dtype=np.int64)

        frontier = register(codes(np.array([ldgba.initial]), np.array([full])))
        batches = []
        while len(frontier):
            q = rep[frontier // width]
            t = frontier % width
            q2 = ldgba.delta[q].astype(np.int64)
            t2, acc, done = frontier_update(t[:, None], set_mask[q2], full)
            nxt = codes(q2, t2)
            eps_q = ldgba.eps[q].astype(np.int64)
            eps_codes = np.where(eps_q >= 0, codes(np.maximum(eps_q, 0), np.broadcast_to(t[:, None], eps_q.shape)), -1)
            batches.append((frontier, nxt, acc, done, eps_codes))
            frontier = register(np.concatenate([nxt.ravel(), eps_codes[eps_codes >= 0]]))
            if len(order) > limit:
                from deepqsq.automata.construct import too_large

                raise too_large("E-LDGBA", len(order), limit)
        n = len(order)
        order_arr = np.array(order, dtype=np.int64)
        sorter = np.argsort(order_arr)

        def lookup(c: np.ndarray) -> np.ndarray:
            return sorter[np.searchsorted(order_arr, c, sorter=sorter)]

        out_next = np.empty((n, ldgba.n_letters), dtype=np.int32)
        out_acc = np.empty((n, ldgba.n_letters), dtype=bool)
        out_round = np.empty((n, ldgba.n_letters), dtype=bool)
        out_eps = np.empty((n, ldgba.n_eps), dtype=np.int32)
        for src, nxt, acc, done, eps_codes in batches:
            at = lookup(src)
            out_next[at] = lookup(nxt)
            out_acc[at] = acc
            out_round[at] = done
            if ldgba.n_eps:
                out_eps[at] = np.where(eps_codes >= 0, lookup(np.where(eps_codes >= 0, eps_codes, order_arr[0])), -1)
        q_arr = rep[order_arr // width].astype(np.int32)
        t_arr = order_arr % width
        arrays = dict(
            q=q_arr,
            frontier=t_arr,
            next=out_next,
            accepting=out_acc,
            round=out_round,
            eps_next=out_eps,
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

    def describe(self, e: int) -> str:
        """State ``e`` in plain words, for readers who have not met the automaton.

        ``"safety violated"`` and ``"task failed"`` for the two kinds of sink;
        ``"task done"`` where every letter keeps the run in every accepting set;
        ``"not committed: an ε-move picks the goal"`` for a state of ``Q_N`` from
        which ε-moves lead on; otherwise ``"to visit: ..."``, the accepting sets still
        to visit in this round (the frontier), each named by
        :meth:`~deepqsq.automata.ldgba.LDGBA.set_words` from the automaton state.
        """
        q = int(self.q[e])
        if self.violation[e]:
            return "safety violated"
        if self.sink[e]:
            return "task failed"
        every = self.ldgba.accepting_sets.all(axis=0)
        if every[q] and every[self.ldgba.delta[q]].all():
            return "task done"
        if self.eps_available[e].any():
            return "not committed: an ε-move picks the goal"
        words = self.ldgba.set_words(q)
        todo = [words[j] for j in range(self.n_sets) if (int(self.frontier[e]) >> j) & 1]
        return "to visit: " + ", ".join(todo)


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
