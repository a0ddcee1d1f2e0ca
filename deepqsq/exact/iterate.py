"""Interval iteration (compiled): sound lower and upper bounds on reachability values.

One kernel serves MDPs and Markov chains (a chain is an MDP with one choice per
state). It runs Gauss-Seidel sweeps of the Bellman operator

    v(x) = max over exit choices c of the states of x's unit of
           sum_{y outside the unit} P(c, y) v(y) / sum_{y outside the unit} P(c, y)

on a lower bound ``lo`` (which starts at a valid lower bound, e.g. 0, and only
rises) and an upper bound ``hi`` (which starts at a valid upper bound, e.g. 1, and
only falls), over *units*: a unit is a set of states that share one value (a maximal
end component of the undecided states, collapsed as in Haddad and Monmege 2018 and
Baier et al., CAV 2017) or a single state. Choices that stay inside their unit are
not exits; without them the operator has a unique fixed point on the undecided
states, so the upper bound converges too. Moves back into the unit (self-loops
included) are left out and the rest divided by their probability: the same values
(for the model whose rows are divided by their sums), counted in moves, not steps.

Each update is the operator applied to valid bounds and **rounded outwards**: a sum
of ``k`` non-negative float64 products is within a relative ``2 k eps`` of its exact
value, the sum of the probabilities within ``k eps``, the quotient within ``eps``
(``eps = 2^-53``); the lower bound is scaled down by ``(3k + 4) eps``, the upper one up
(and 2^-1070 per term is allowed for underflow, 16 times the most a subnormal
result can lose). So ``lo <= value <= hi`` holds
exactly after every sweep, for the model whose rows are the float64 probabilities
divided by their sums.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_EPS = 2.0**-53
_UNDERFLOW = 2.0**-1070


@njit(cache=True)
def interval_sweeps(
    unit_ptr: np.ndarray,
    unit_states: np.ndarray,
    unit_of: np.ndarray,
    choice_ptr: np.ndarray,
    tr_ptr: np.ndarray,
    tr_dst: np.ndarray,
    tr_prob: np.ndarray,
    exit_ok: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    gap_goal: float,
    max_sweeps: int,
) -> tuple[int, float]:
    """Gauss-Seidel sweeps over the units in order, in place on ``lo`` and ``hi``.

    Args:
        unit_ptr, unit_states: CSR of the units: unit ``u`` holds the states
            ``unit_states[unit_ptr[u]:unit_ptr[u + 1]]``; states in no unit keep
            their values.
        unit_of: int64 per state: its unit (-1 for states in no unit).
        choice_ptr, tr_ptr, tr_dst, tr_prob: the model's CSR over choices and
            transitions (:class:`~deepqsq.exact.product.ExactProduct`).
        exit_ok: bool per choice: the choice counts (it does not stay inside its unit).
        lo, hi: float64 per state: the bounds in ``[0, 1]``, updated in place.
        gap_goal: Stop once ``max(hi - lo) <= gap_goal`` over the units' states.
        max_sweeps: Stop after this many sweeps.

    Returns:
        ``(sweeps done, max(hi - lo) over the units' states)``.

    """
    n_units = unit_ptr.shape[0] - 1
    gap = np.inf
    for sweep in range(max_sweeps):
        gap = 0.0
        for u in range(n_units):
            best_lo = 0.0
            best_hi = 0.0
            unit = unit_of[unit_states[unit_ptr[u]]]
            for k in range(unit_ptr[u], unit_ptr[u + 1]):
                x = unit_states[k]
                for c in range(choice_ptr[x], choice_ptr[x + 1]):
                    if not exit_ok[c]:
                        continue
                    s_lo = 0.0
                    s_hi = 0.0
                    mass = 0.0
                    terms = 0
                    for t in range(tr_ptr[c], tr_ptr[c + 1]):
                        y = tr_dst[t]
                        if unit >= 0 and unit_of[y] == unit:
                            continue
                        s_lo += tr_prob[t] * lo[y]
                        s_hi += tr_prob[t] * hi[y]
                        mass += tr_prob[t]
                        terms += 1
                    if terms == 0 or mass <= 0.0:
                        continue
                    widen = (3.0 * terms + 4.0) * _EPS
                    tiny = terms * _UNDERFLOW
                    v_lo = (s_lo / mass) * (1.0 - widen) - tiny / mass
                    v_hi = (s_hi / mass) * (1.0 + widen) + tiny / mass
                    if v_lo > best_lo:
                        best_lo = v_lo
                    if v_hi > best_hi:
                        best_hi = v_hi
            best_hi = min(best_hi, 1.0)
            for k in range(unit_ptr[u], unit_ptr[u + 1]):
                x = unit_states[k]
                if best_lo > lo[x]:
                    lo[x] = best_lo
                if best_hi < hi[x]:
                    hi[x] = best_hi
                if hi[x] - lo[x] > gap:
                    gap = hi[x] - lo[x]
        if gap <= gap_goal:
            return sweep + 1, gap
    return max_sweeps, gap


@njit(cache=True)
def prob1_max_kernel(
    n: int,
    choice_ptr: np.ndarray,
    tr_ptr: np.ndarray,
    tr_dst: np.ndarray,
    pred_ptr: np.ndarray,
    pred_tr: np.ndarray,
    tr_owner: np.ndarray,
    choice_owner: np.ndarray,
    target: np.ndarray,
) -> np.ndarray:
    """The states from which some policy reaches ``target`` with probability 1.

    Greatest fixpoint over ``U`` (starting from all states): keep the states that
    reach ``target`` through choices whose successors all lie in ``U``; each round
    is one backward search over the transitions into reached states.

    Args:
        pred_ptr, pred_tr: CSR of the transitions entering each state.
        tr_owner: the choice of each transition; choice_owner: the state of each choice.

    """
    u = np.ones(n, dtype=np.bool_)
    n_choices = choice_ptr[n]
    stays = np.zeros(n_choices, dtype=np.bool_)
    reached = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    while True:
        for c in range(n_choices):
            ok = u[choice_owner[c]]
            if ok:
                for t in range(tr_ptr[c], tr_ptr[c + 1]):
                    if not u[tr_dst[t]]:
                        ok = False
                        break
            stays[c] = ok
        head = 0
        tail = 0
        for x in range(n):
            reached[x] = target[x] and u[x]
            if reached[x]:
                queue[tail] = x
                tail += 1
        while head < tail:
            y = queue[head]
            head += 1
            for k in range(pred_ptr[y], pred_ptr[y + 1]):
                c = tr_owner[pred_tr[k]]
                x = choice_owner[c]
                if stays[c] and not reached[x]:
                    reached[x] = True
                    queue[tail] = x
                    tail += 1
        same = True
        for x in range(n):
            if reached[x] != u[x]:
                same = False
            u[x] = reached[x]
        if same:
            return u
