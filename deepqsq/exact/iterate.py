"""Interval iteration (compiled): sound lower and upper bounds on reachability values.

One kernel serves MDPs and Markov chains (a chain is an MDP with one choice per
state). It runs Gauss-Seidel sweeps of the Bellman operator

    v(x) = max over exit choices c of the states of x's unit of sum_y P(c, y) v(y)

on a lower bound ``lo`` (which starts at a valid lower bound, e.g. 0, and only
rises) and an upper bound ``hi`` (which starts at a valid upper bound, e.g. 1, and
only falls), over *units*: a unit is a set of states that share one value (a maximal
end component of the undecided states, collapsed as in Haddad and Monmege 2018 and
Baier et al., CAV 2017) or a single state. Choices that stay inside their unit are
not exits; without them the operator has a unique fixed point on the undecided
states, so the upper bound converges too. Each update is the operator applied to
valid bounds, so ``lo <= value <= hi`` holds after every sweep (up to floating-point
rounding, about 1e-16 relative per operation).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def interval_sweeps(
    unit_ptr: np.ndarray,
    unit_states: np.ndarray,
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
        choice_ptr, tr_ptr, tr_dst, tr_prob: the model's CSR over choices and
            transitions (:class:`~deepqsq.exact.product.ExactProduct`).
        exit_ok: bool per choice: the choice counts (it does not stay inside its unit).
        lo, hi: float64 per state: the bounds, updated in place.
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
            for k in range(unit_ptr[u], unit_ptr[u + 1]):
                x = unit_states[k]
                for c in range(choice_ptr[x], choice_ptr[x + 1]):
                    if not exit_ok[c]:
                        continue
                    s_lo = 0.0
                    s_hi = 0.0
                    for t in range(tr_ptr[c], tr_ptr[c + 1]):
                        y = tr_dst[t]
                        s_lo += tr_prob[t] * lo[y]
                        s_hi += tr_prob[t] * hi[y]
                    if s_lo > best_lo:
                        best_lo = s_lo
                    if s_hi > best_hi:
                        best_hi = s_hi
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


# ------------------------------------------------------------ exact-ish checks
# An upper bound on Pmax is certified as a pre-fixed point of the Bellman operator,
# B(u) <= u. That check must not carry an absolute slack: where a choice stays put with
# probability 1 - 1e-10, B(u)(x) - u(x) is 1e-10 times the gap to the true value, and
# any slack larger than that would accept a bound below Pmax. So the check is written
# per choice ``c`` of a state of unit ``U`` (``u`` constant on units) as
#
#     excess(c) = sum_{y outside U} P(c, y) (u(y) - u(U)) <= 0
#
# (moves inside the unit drop out exactly, and a constant u passes exactly, whatever
# the rounding of sum_y P(c, y)), summed in double-double arithmetic (Dekker's
# two-product, Knuth's two-sum: about 1e-32 relative error). It then holds exactly for
# the model whose rows are the given probabilities divided by their sum.
#
# Where near-optimal choices let a policy drift for 10^12 steps among states of slightly
# different values, no float64 candidate passes: its rounding noise (1e-16 per state)
# accumulates along the drift. Then the caller falls back to interval iteration, whose
# bounds are sound but may stay wide (the reported precision says so).


@njit(cache=True, inline="always")
def _two_sum(a: float, b: float) -> tuple[float, float]:
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@njit(cache=True, inline="always")
def _two_prod(a: float, b: float) -> tuple[float, float]:
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@njit(cache=True, inline="always")
def _excess(c: int, tr_ptr, tr_dst, tr_prob, u, w: float, unit_of, unit: int) -> tuple[float, float, float]:
    """``(excess, mass, value)`` of choice ``c`` against the unit value ``w``:
    ``sum P(c, y) (u(y) - w)`` over the successors ``y`` outside ``unit`` in
    double-double (exact to about 1e-32 of ``sum P(c, y) |u(y) - w|``), their
    probability mass and ``sum P(c, y) u(y)`` (for the conditional exit value).
    """
    hi = 0.0
    lo = 0.0
    mass = 0.0
    value = 0.0
    for t in range(tr_ptr[c], tr_ptr[c + 1]):
        y = tr_dst[t]
        if unit_of[y] == unit:
            continue
        d, d_err = _two_sum(u[y], -w)
        p, p_err = _two_prod(tr_prob[t], d)
        hi, e = _two_sum(hi, p)
        lo += e + p_err + tr_prob[t] * d_err
        mass += tr_prob[t]
        value += tr_prob[t] * u[y]
    return hi + lo, mass, value


@njit(cache=True)
def raise_unit_sweeps(
    unit_ptr: np.ndarray,
    unit_states: np.ndarray,
    unit_of: np.ndarray,
    choice_ptr: np.ndarray,
    tr_ptr: np.ndarray,
    tr_dst: np.ndarray,
    tr_prob: np.ndarray,
    u: np.ndarray,
    max_sweeps: int,
) -> tuple[int, bool]:
    """Raise a candidate upper bound, constant on units, towards a pre-fixed point.

    Gauss-Seidel sweeps over the units: where a choice of a unit's states has
    ``excess(c) > 0`` (the check above), the unit's value rises to that choice's
    conditional exit value ``sum_{y outside} P(c, y) u(y) / mass(c)``, rounded up (at
    least one ulp), capped at 1. A sweep that raises nothing proves ``B(u) <= u``: a
    pre-fixed point, an upper bound on maximal reachability (Knaster-Tarski),
    whatever the end components. Near a fixed point whose chain drifts, raising
    creeps by ulps for as many sweeps as the chain's absorption time; the caller
    gives up after a budget of sweeps (see above).

    Args:
        unit_ptr, unit_states: CSR of the units.
        unit_of: int64 per state: its unit, -1 for states outside every unit (fixed).

    Returns:
        ``(sweeps done, verified)``.

    """
    n_units = unit_ptr.shape[0] - 1
    for sweep in range(max_sweeps):
        raised = 0
        for v in range(n_units):
            w = u[unit_states[unit_ptr[v]]]
            target = w
            for k in range(unit_ptr[v], unit_ptr[v + 1]):
                x = unit_states[k]
                for c in range(choice_ptr[x], choice_ptr[x + 1]):
                    excess, mass, value = _excess(c, tr_ptr, tr_dst, tr_prob, u, w, unit_of, v)
                    if excess > 0.0 and mass > 0.0:
                        cond = np.nextafter(value / mass, np.inf)
                        if cond <= w:
                            cond = np.nextafter(w, np.inf)
                        if cond > target:
                            target = cond
            if target > w:
                target = min(target, 1.0)
                for k in range(unit_ptr[v], unit_ptr[v + 1]):
                    u[unit_states[k]] = target
                raised += 1
        if raised == 0:
            return sweep + 1, True
    return max_sweeps, False
