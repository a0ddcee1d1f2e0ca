"""LTL → LDGBA (Definition 1) with Spot, limit-deterministic for every formula.

The construction (docs/paper.md, automata) starts from Spot's *deterministic* automaton with
generic (Emerson-Lei) transition-based acceptance, which keeps the product good for
MDPs: no probability is lost by the agent resolving nondeterminism.

* If the acceptance is already generalized Büchi (``Inf(i_1) & ... & Inf(i_k)``,
  ``t`` included), the automaton is used as it is: ``Q = Q_D``, no ε-moves.
* Otherwise the acceptance is put in disjunctive normal form; each disjunct reads
  ``Fin(E) & Inf(i_1) & ... & Inf(i_k)``. ``Q_N`` is a copy of the deterministic
  automaton without acceptance; ``Q_D`` holds one copy per disjunct with the edges
  coloured in ``E`` removed and generalized Büchi acceptance on ``i_1..i_k``. An
  ε-move leads from a state of ``Q_N`` to its twin in a copy, where that twin lies on
  an accepting cycle of the copy (jumping earlier never helps: ``Q_N`` keeps tracking
  the deterministic state, so the jump can always wait).

Transition-based marks become state-based accepting sets by splitting each state of a
copy by the marks of the edge that entered it: ``(q, m)`` is in ``F_j`` iff ``i_j ∈ m``.
A copy with fewer than ``f`` Inf-colours puts its states in the remaining sets (they
are satisfied trivially); a copy without Inf-colours (a safety or co-Büchi disjunct)
therefore puts every state in every set. Twins entered by an ε-move carry no mark, so
ε-moves never count as visits.

The safety part ``G phi_safe`` (top-level safety conjuncts) is tracked by a product
with Spot's deterministic monitor of it: whatever the rest of the automaton does, a
step that the monitor rejects enters the *violation* sink. All other states from which
no accepting run starts (Definition 3) are merged into one *reject* sink. Missing Spot
edges lead there too, so ``delta`` is total.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from deepqsq.automata.ldgba import LDGBA
from deepqsq.automata.spot_adapter import (
    DetTables,
    acceptance_disjuncts,
    atomic_propositions,
    parse_formula,
    read_deterministic,
    safety_conjuncts,
    translate_deterministic,
    translate_monitor,
)
from deepqsq.errors import FormulaError
from deepqsq.graphs import backward_reachable, nontrivial_components, strongly_connected

MAX_APS = 16
"""Largest number of atomic propositions: the tables have ``2**|AP|`` columns."""

MAX_AUTOMATON_STATES = 20_000
"""Default limit on the states of the deterministic automaton, the LDGBA and the
E-LDGBA (``task.max_automaton_states``): past it the tables (states x ``2**|AP|``
letters) and the product grow beyond what training can use, and a formula such as a
long chain of nested ``F``/``U`` would otherwise spend minutes and gigabytes first."""

_VIOL = ("violation",)


def too_large(what: str, n: int, limit: int) -> FormulaError:
    """The one-line error for an automaton past ``limit`` states."""
    return FormulaError(
        f"the formula's {what} has more than {limit} states ({n} so far); simplify the formula or raise "
        "task.max_automaton_states"
    )


def _reject(ms: int) -> tuple:
    """The reject sink, still tracking the safety monitor's state ``ms``."""
    return ("reject", ms)


def translate(formula: Any, max_states: int = MAX_AUTOMATON_STATES) -> LDGBA:
    """Translate an LTL formula into an LDGBA that is good for MDPs.

    Args:
        formula: An LTL formula in Spot's syntax, e.g. ``"(FG a | FG b) & G !c"``.
        max_states: Largest number of states of Spot's deterministic automaton and of
            the LDGBA.

    Returns:
        The :class:`LDGBA`, with a total transition table over ``2**|AP|`` letters,
        state-based accepting sets, ε-moves from ``Q_N`` to ``Q_D`` only, merged
        rejecting sinks, and the violation sink of the safety part.

    Raises:
        FormulaError: When the formula does not parse, is not LTL, has more than
            :data:`MAX_APS` atomic propositions or an automaton past ``max_states``.

    """
    import spot

    f = parse_formula(formula)
    aps = atomic_propositions(f)
    if len(aps) > MAX_APS:
        raise FormulaError(f"formula has {len(aps)} atomic propositions; at most {MAX_APS} are supported")
    det = read_deterministic(translate_deterministic(f), aps)
    if det.succ.shape[0] > max_states:
        raise too_large("deterministic automaton", det.succ.shape[0], max_states)
    safety = safety_conjuncts(f)
    safety_formula = spot.formula.And(safety) if safety else None
    monitor = read_deterministic(translate_monitor(safety_formula), aps) if safety else None
    builder = _Builder(str(f), aps, det, monitor, None if safety_formula is None else str(safety_formula))
    return builder.build(max_states)


def _accepting_cycle_states(det: DetTables, fin: int, inf: tuple[int, ...]) -> np.ndarray:
    """bool per deterministic state: it lies in an SCC of the copy without ``fin``
    edges whose inner edges carry every colour of ``inf`` (an accepting cycle).
    """
    n, n_letters = det.succ.shape
    q, letter = np.nonzero((det.succ >= 0) & ((det.marks & fin) == 0))
    dst = det.succ[q, letter]
    marks = det.marks[q, letter]
    _, labels = strongly_connected(n, q, dst)
    nontrivial = nontrivial_components(n, q, dst, labels)
    need = 0
    for c in inf:
        need |= 1 << c
    inner = labels[q] == labels[dst]
    covered = np.zeros(len(nontrivial), dtype=np.int64)
    np.bitwise_or.at(covered, labels[q[inner]], marks[inner])
    good = nontrivial & ((covered & need) == need)
    return good[labels]


class _Builder:
    """Breadth-first construction of the reachable part of the LDGBA."""

    def __init__(
        self, formula: str, aps: tuple[str, ...], det: DetTables, monitor: DetTables | None, safety: str | None
    ) -> None:
        self.formula, self.aps, self.det, self.safety = formula, aps, det, safety
        n_letters = 1 << len(aps)
        if monitor is None:
            monitor = DetTables(
                succ=np.zeros((1, n_letters), dtype=np.int32),
                marks=np.zeros((1, n_letters), dtype=np.int64),
                initial=0,
                acceptance=None,
                num_sets=0,
            )
        self.monitor = monitor
        self.n_letters = n_letters
        terms = acceptance_disjuncts(det.acceptance)
        if terms is None:  # generalized Büchi already: one deterministic copy, no Q_N
            inf, _ = det.acceptance.used_inf_fin_sets()
            self.copies = [(0, tuple(int(c) for c in inf.sets()))]
            self.has_qn = False
        else:
            self.copies = terms
            self.has_qn = True
        self.n_sets = max([1] + [len(inf) for _, inf in self.copies])
        self.jump_ok = [_accepting_cycle_states(det, fin, inf) for fin, inf in self.copies]

    # Keys: ("N", q, ms) for Q_N, ("D", k, q, m, ms) for copy k, ("reject", ms), _VIOL;
    # ms is the state of the safety monitor.
    def _successors(self, key: tuple) -> list[tuple]:
        if key == _VIOL:
            return [key] * self.n_letters
        det, mon = self.det, self.monitor
        ms = key[-1]
        ms_next = mon.succ[ms]
        if key[0] == "reject":
            return [_VIOL if m < 0 else _reject(int(m)) for m in ms_next]
        if key[0] == "N":
            q = key[1]
            q_next = det.succ[q]
            ok = q_next >= 0
            m_next = np.zeros(self.n_letters, dtype=np.int64)
            copy = None
        else:
            copy, q = key[1], key[2]
            fin, inf = self.copies[copy]
            q_next = det.succ[q]
            marks = det.marks[q]
            ok = (q_next >= 0) & ((marks & fin) == 0)
            m_next = np.zeros(self.n_letters, dtype=np.int64)
            for j, c in enumerate(inf):
                m_next |= ((marks >> c) & 1) << j
        out = []
        for letter in range(self.n_letters):
            if ms_next[letter] < 0:
                out.append(_VIOL)
            elif not ok[letter]:
                out.append(_reject(int(ms_next[letter])))
            elif copy is None:
                out.append(("N", int(q_next[letter]), int(ms_next[letter])))
            else:
                out.append(("D", copy, int(q_next[letter]), int(m_next[letter]), int(ms_next[letter])))
        return out

    def _eps(self, key: tuple) -> list[tuple | None]:
        if key[0] != "N":
            return [None] * len(self.copies)
        q, ms = key[1], key[2]
        return [("D", k, q, 0, ms) if self.jump_ok[k][q] else None for k in range(len(self.copies))]

    def _in_sets(self, key: tuple) -> list[bool]:
        if key[0] != "D":
            return [False] * self.n_sets
        _, inf = self.copies[key[1]]
        m = key[3]
        return [j >= len(inf) or bool((m >> j) & 1) for j in range(self.n_sets)]

    def _name(self, key: tuple) -> str:
        if key == _VIOL:
            return "violation"
        mon = f"/m{key[-1]}" if self.monitor.succ.shape[0] > 1 else ""
        if key[0] == "reject":
            return f"reject{mon}"
        if key[0] == "N":
            return f"N:{key[1]}{mon}"
        _, k, q, m, _ = key
        prefix = f"D{k + 1}" if self.has_qn else "D"
        marks = "{" + ",".join(str(j) for j in range(self.n_sets) if (m >> j) & 1) + "}" if m else ""
        return f"{prefix}:{q}{marks}{mon}"

    def build(self, max_states: int = MAX_AUTOMATON_STATES) -> LDGBA:
        if self.has_qn:
            init = ("N", self.det.initial, self.monitor.initial)
        else:
            init = ("D", 0, self.det.initial, 0, self.monitor.initial)
        index: dict[tuple, int] = {init: 0}
        keys = [init]
        succ_rows: list[list[tuple]] = []
        eps_rows: list[list[tuple | None]] = []
        i = 0
        while i < len(keys):
            if len(keys) > max_states:
                raise too_large("LDGBA", len(keys), max_states)
            key = keys[i]
            succ = self._successors(key)
            eps = self._eps(key)
            for nxt in [*succ, *[e for e in eps if e is not None]]:
                if nxt not in index:
                    index[nxt] = len(keys)
                    keys.append(nxt)
            succ_rows.append(succ)
            eps_rows.append(eps)
            i += 1
        n = len(keys)
        delta = np.array([[index[k] for k in row] for row in succ_rows], dtype=np.int64).reshape(n, -1)
        eps = np.array([[-1 if k is None else index[k] for k in row] for row in eps_rows], dtype=np.int64)
        eps = eps.reshape(n, len(self.copies))
        in_sets = np.array([self._in_sets(k) for k in keys], dtype=bool).reshape(n, self.n_sets).T
        return self._finish(keys, delta, eps, in_sets)

    def _finish(self, keys: list[tuple], delta: np.ndarray, eps: np.ndarray, in_sets: np.ndarray) -> LDGBA:
        n = len(keys)
        # Definition 3: a sink is a state from which no accepting cycle is reachable.
        src = np.concatenate([np.repeat(np.arange(n), delta.shape[1]), np.nonzero(eps >= 0)[0]])
        dst = np.concatenate([delta.ravel(), eps[eps >= 0]])
        _, labels = strongly_connected(n, src, dst)
        good = nontrivial_components(n, src, dst, labels)
        for row in in_sets:
            hit = np.zeros(len(good), dtype=bool)
            hit[labels[row]] = True
            good &= hit
        live = backward_reachable(n, src, dst, good[labels])
        is_viol = np.array([k == _VIOL for k in keys])
        dead = ~live & ~is_viol
        # Renumber: live states in discovery order, then one reject sink per monitor
        # state (the safety part is still watched after the rest is lost), then the
        # violation sink.
        order = list(np.flatnonzero(live))
        names = [self._name(keys[q]) for q in order]
        deterministic = [keys[q][0] == "D" for q in order]
        n_live = len(order)
        mon = self.monitor
        reject_ms = sorted({int(keys[q][-1]) for q in np.flatnonzero(dead)})
        todo = list(reject_ms)
        while todo:  # close under the monitor's non-violating moves
            for m2 in mon.succ[todo.pop()]:
                if m2 >= 0 and int(m2) not in reject_ms:
                    reject_ms.append(int(m2))
                    todo.append(int(m2))
        reject_ms.sort()
        reject_at = {ms: n_live + i for i, ms in enumerate(reject_ms)}
        names += [self._name(_reject(ms)) for ms in reject_ms]
        deterministic += [True] * len(reject_ms)
        can_violate = is_viol.any() or any((mon.succ[ms] < 0).any() for ms in reject_ms)
        viol = len(names) if can_violate else -1
        if can_violate:
            names.append("violation")
            deterministic.append(True)
        new_index = np.full(n, -1, dtype=np.int64)
        new_index[order] = np.arange(n_live)
        for q in np.flatnonzero(dead):
            new_index[q] = reject_at[int(keys[q][-1])]
        new_index[is_viol] = viol
        m = len(names)
        new_delta = np.empty((m, delta.shape[1]), dtype=np.int32)
        new_delta[:n_live] = new_index[delta[order]]
        for ms, at in reject_at.items():
            new_delta[at] = np.where(mon.succ[ms] < 0, viol, [reject_at.get(int(x), -1) for x in mon.succ[ms]])
        if viol >= 0:
            new_delta[viol] = viol
        new_eps = np.full((m, eps.shape[1]), -1, dtype=np.int32)
        e = eps[order]
        targets = np.where(e >= 0, new_index[np.maximum(e, 0)], -1)
        targets[(targets >= n_live)] = -1  # jumps into sinks are useless
        new_eps[:n_live] = targets
        new_eps = new_eps[:, (new_eps >= 0).any(axis=0)]
        sets = np.zeros((self.n_sets, m), dtype=bool)
        sets[:, :n_live] = in_sets[:, order]
        sink = np.zeros(m, dtype=bool)
        sink[n_live:] = True
        violation = np.zeros(m, dtype=bool)
        if viol >= 0:
            violation[viol] = True
        initial = int(new_index[0])
        return LDGBA(
            formula=self.formula,
            aps=self.aps,
            delta=new_delta,
            eps=new_eps,
            deterministic=np.array(deterministic, dtype=bool),
            accepting_sets=sets,
            sink=sink,
            violation=violation,
            initial=initial,
            state_names=tuple(names),
            safety_formula=self.safety,
            unsafe_aps=self._unsafe_aps(),
        )

    def _unsafe_aps(self) -> tuple[str, ...]:
        """Propositions whose letter alone violates the safety part from the start."""
        mon = self.monitor
        if self.safety is None or mon.succ[mon.initial, 0] < 0:
            return ()
        return tuple(p for i, p in enumerate(self.aps) if mon.succ[mon.initial, 1 << i] < 0)
