"""Sound solvers on an :class:`~deepqsq.exact.product.ExactProduct` and on Markov chains.

Every value these functions return comes as an interval ``[lower, upper]`` that
contains the true value (:class:`Bounds`); docs/evaluation.md states the method and
the guarantee.

* **Maximal end components** (MECs) by repeated SCC decomposition; an MEC is accepting
  when one of its choices has an accepting transition (the product's acceptance is
  Büchi on accepting transitions).
* **Maximal reachability** (:func:`max_reach`): exact graph analysis first (the states
  that cannot reach the target get exactly 0, the states from which some policy
  reaches it with probability 1 get exactly 1), then *interval iteration* on the
  rest, with the end components there collapsed, until the bounds are ``2 *
  precision`` apart. The policy is read off the lower bound (only choices that
  justify it, attractor tie-breaking so that no run is trapped or drifts), and its
  own value is bounded soundly by :func:`chain_reach`.
* **Markov chains** (:func:`chain_reach`): graph analysis first (0 and 1 exactly),
  then a sparse LU solve whose result is turned into *certified* bounds (a lower
  bound that the chain's operator can only raise and an upper bound it can only lower,
  each checked numerically), falling back to interval iteration where the linear
  system is too ill-conditioned for the certificate to be tight.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from deepqsq.exact.attractor import ChoiceModel, attractor
from deepqsq.exact.iterate import (
    interval_sweeps,
    prob1_max_kernel,
    raise_unit_sweeps,
)
from deepqsq.exact.mec import EndComponents, end_components
from deepqsq.graphs import backward_reachable, strongly_connected

DEFAULT_PRECISION = 1e-9
"""Absolute error bound the solvers aim for: the true value lies within this of the
reported value (``(lower + upper) / 2``)."""

MAX_SECONDS = 120.0
"""Interval iteration gives up after this long and reports the precision reached (only
models that defeat every other stage get there; the result then depends on the
machine's speed, and the reported precision says how far it got)."""

_SWEEPS_PER_CALL = 200
"""Sweeps per compiled call between checks of the clock."""


@dataclass(frozen=True, eq=False)
class Bounds:
    """Sound bounds on a value per state.

    Attributes:
        lower, upper: float64 ``(n,)``: the true value lies in ``[lower, upper]``.
        method: How the bounds were obtained (``"graph"``: exact qualitative analysis
            only; ``"certified LU"``; ``"interval iteration"``).
        sweeps: Interval-iteration sweeps done (0 if none).

    """

    lower: np.ndarray
    upper: np.ndarray
    method: str
    sweeps: int = 0

    @property
    def value(self) -> np.ndarray:
        """The midpoint: within :attr:`precision` of the true value in every state."""
        return np.clip((self.lower + self.upper) / 2, 0.0, 1.0)

    @property
    def precision(self) -> float:
        """``max (upper - lower) / 2``: the guaranteed absolute error of :attr:`value`."""
        return float(np.max(self.upper - self.lower, initial=0.0) / 2)


# ------------------------------------------------------------------ qualitative
def _stays(p: ChoiceModel, inside: np.ndarray) -> np.ndarray:
    """bool ``(n_choices,)``: every successor of the choice lies in ``inside``."""
    leave = np.zeros(p.n_choices, dtype=bool)
    leave[p.tr_choice[~inside[p.tr_dst]]] = True
    return ~leave


def prob1_max(p: ChoiceModel, target: np.ndarray) -> np.ndarray:
    """States from which some policy reaches ``target`` with probability 1.

    Greatest fixpoint over ``U``: keep the states that reach ``target`` using only
    choices that never leave ``U`` (each round one backward search, compiled).
    """
    tc = p.tr_choice
    order = np.argsort(p.tr_dst, kind="stable")
    pred_ptr = np.searchsorted(p.tr_dst[order], np.arange(p.n_states + 1)).astype(np.int64)
    return prob1_max_kernel(
        p.n_states,
        p.choice_ptr.astype(np.int64),
        p.tr_ptr.astype(np.int64),
        p.tr_dst.astype(np.int64),
        pred_ptr,
        order.astype(np.int64),
        tc.astype(np.int64),
        p.choice_state.astype(np.int64),
        np.asarray(target, dtype=bool),
    )


def _state_max(p: ChoiceModel, q: np.ndarray) -> np.ndarray:
    """Per state, the max of a per-choice vector (-inf for states without choices)."""
    ptr = p.choice_ptr
    has = np.diff(ptr) > 0
    out = np.full(p.n_states, -np.inf)
    out[has] = np.maximum.reduceat(q, ptr[:-1][has])
    return out


def _matrix(p: ChoiceModel):
    import scipy.sparse as sp

    return sp.csr_matrix((p.tr_prob, p.tr_dst, p.tr_ptr), shape=(p.n_choices, p.n_states))


# ------------------------------------------------------------ interval iteration
@dataclass(frozen=True, eq=False)
class _Units:
    """The undecided states grouped for interval iteration.

    Attributes:
        ptr, states: CSR of the units (collapsed MECs of the ``maybe`` sub-MDP, single
            states otherwise), in Gauss-Seidel order: nearest to the settled states first.
        exit_ok: bool ``(n_choices,)``: the choice leaves its unit (counts in a sweep).
        inner: bool ``(n_choices,)``: the choice stays inside a collapsed MEC.

    """

    ptr: np.ndarray
    states: np.ndarray
    exit_ok: np.ndarray
    inner: np.ndarray


def _units(p: ChoiceModel, maybe: np.ndarray, settled: np.ndarray) -> _Units:
    cs = p.choice_state
    mecs = end_components(p, _stays(p, maybe) & maybe[cs])
    states = np.flatnonzero(maybe)
    unit = np.where(mecs.label[states] >= 0, mecs.label[states], -1)
    n_mec = int(mecs.label.max(initial=-1)) + 1
    single = unit < 0
    unit[single] = n_mec + np.arange(int(single.sum()))
    dist = _distance_to(p, settled)
    key = np.full(int(unit.max(initial=-1)) + 1, np.inf)
    np.minimum.at(key, unit, dist[states])
    order = np.lexsort((unit, key[unit]))
    states, unit = states[order], unit[order]
    bounds = np.flatnonzero(np.r_[True, unit[1:] != unit[:-1]])
    ptr = np.r_[bounds, len(states)].astype(np.int64)
    return _Units(ptr=ptr, states=states.astype(np.int64), exit_ok=~mecs.choice_in, inner=mecs.choice_in)


def _distance_to(p: ChoiceModel, goal: np.ndarray) -> np.ndarray:
    """Breadth-first distance (in steps) from every state to ``goal`` (inf if none)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    n = p.n_states
    goals = np.flatnonzero(goal)
    if not len(goals):
        return np.full(n, np.inf)
    src, dst = p.choice_state[p.tr_choice], p.tr_dst
    graph = sp.csr_matrix((np.ones(len(src)), (dst, src)), shape=(n, n))
    return dijkstra(graph, directed=True, unweighted=True, indices=goals, min_only=True)


def _iterate(
    p: ChoiceModel, units: _Units, lo, hi, precision: float, max_seconds: float, max_sweeps: int | None = None
) -> int:
    """Interval iteration on the units' states, in place; returns the sweeps done.

    Stops at ``2 * precision``, after ``max_sweeps`` sweeps, or after ``max_seconds``.
    Between compiled chunks, units already within ``2 * precision`` are dropped from
    the sweeps (their bounds stay valid and only ever tighten).
    """
    args = (p.choice_ptr, p.tr_ptr, p.tr_dst, p.tr_prob.astype(np.float64), units.exit_ok)
    ptr, states = units.ptr, units.states
    deadline = time.monotonic() + max_seconds
    sweeps = 0
    while len(states):
        chunk = _SWEEPS_PER_CALL if max_sweeps is None else min(_SWEEPS_PER_CALL, max_sweeps - sweeps)
        done, gap = interval_sweeps(ptr, states, *args, lo, hi, 2.0 * precision, chunk)
        sweeps += done
        if gap <= 2.0 * precision or time.monotonic() > deadline or sweeps == max_sweeps:
            break
        wide = np.maximum.reduceat(hi[states] - lo[states], ptr[:-1]) > 2.0 * precision
        sizes = np.diff(ptr)[wide]
        states = np.concatenate([states[a:b] for a, b in zip(ptr[:-1][wide], ptr[1:][wide], strict=True)])
        ptr = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    return sweeps


# --------------------------------------------------------- maximal reachability
@dataclass(frozen=True, eq=False)
class Reach:
    """Result of :func:`max_reach`.

    Attributes:
        bounds: Sound bounds on Pmax(reach target) per state.
        policy: int64 ``(n,)``: a choice per state (-1 in ``target``).
        policy_bounds: Sound bounds on the policy's own probability of reaching target;
            ``policy_bounds.lower <= own value <= Pmax <= bounds.upper``.

    """

    bounds: Bounds
    policy: np.ndarray
    policy_bounds: Bounds


ITERATION_FIRST_SWEEPS = 200
"""Interval iteration runs this many sweeps before policy iteration with a certified upper
bound takes over (the upper bound of interval iteration can stall for 10^15 sweeps on
models where some policies drift, e.g. frozen lakes)."""


def max_reach(
    p: ChoiceModel,
    target: np.ndarray,
    precision: float = DEFAULT_PRECISION,
    max_seconds: float = MAX_SECONDS,
) -> Reach:
    """Maximal probability to reach ``target``, and a policy that attains it.

    1. Graph analysis: the states that cannot reach ``target`` get exactly 0, those
       in the probability-1 set exactly 1; the policy there stays in the set and
       moves towards ``target`` (attractor).
    2. Interval iteration (end components collapsed) on the rest, for at most
       :data:`ITERATION_FIRST_SWEEPS` sweeps; the policy takes choices that justify the lower
       bound, towards ``target``.
    3. If the bounds are still wider than ``2 * precision``: policy iteration, each
       policy's values from a certified sparse LU solve; then a candidate upper bound
       ``values + eta t + precision / 2`` is raised by Gauss-Seidel sweeps until the
       Bellman operator cannot raise it, which proves it is an upper bound on Pmax
       (a pre-fixed point). If that fails, interval iteration goes on until
       ``max_seconds``.

    """
    n = p.n_states
    src, dst = p.choice_state[p.tr_choice], p.tr_dst
    can = backward_reachable(n, src, dst, target)
    one = prob1_max(p, target)
    maybe = can & ~one
    lo = one.astype(np.float64)
    hi = (one | maybe).astype(np.float64)
    sweeps = 0
    method = "graph"
    deadline = time.monotonic() + max_seconds
    units = _units(p, maybe, one) if maybe.any() else None
    if units is not None:
        method = "interval iteration"
        sweeps = _iterate(p, units, lo, hi, precision, max_seconds, ITERATION_FIRST_SWEEPS)
    policy = _justified_policy(p, lo, target, one, maybe, units)
    own = _policy_bounds(p, policy, target, precision, max_seconds, _QUICK_SWEEPS)
    if maybe.any() and float(np.max(hi - np.maximum(lo, own.lower))) > 2.0 * precision:
        policy, own, upper = _policy_iteration(p, policy, own, target, one, maybe, units, precision, deadline)
        if upper is not None:
            hi = np.minimum(hi, upper)
            method = "policy iteration, certified"
        elif time.monotonic() < deadline:
            sweeps += _iterate(p, units, lo, hi, precision, deadline - time.monotonic())
    if own.precision > precision and time.monotonic() < deadline:
        own = _policy_bounds(p, policy, target, precision, deadline - time.monotonic())
    lo = np.maximum(lo, own.lower)
    return Reach(bounds=Bounds(lower=lo, upper=hi, method=method, sweeps=sweeps), policy=policy, policy_bounds=own)


_QUICK_SWEEPS = 500
"""Interval-iteration sweeps allowed on a policy's chain during policy iteration (its LU
certificate is what counts; a policy whose chain needs iteration is improved anyway)."""


def _justified_policy(p: ChoiceModel, lo: np.ndarray, target, one, maybe, units: _Units | None) -> np.ndarray:
    """In ``one`` a choice that stays in ``one`` towards ``target``; in ``maybe`` a
    choice whose value under ``lo`` is at least ``lo`` (or one inside a collapsed
    end component), towards ``target``; elsewhere the first choice.
    """
    cs = p.choice_state
    q_lo = _matrix(p) @ lo
    allowed = np.where(one[cs], _stays(p, one), q_lo >= lo[cs] - 1e-12)
    if units is not None:
        allowed |= units.inner
    policy = attractor(p, allowed, target, (one | maybe) & ~target)
    rest = (policy < 0) & ~target & (np.diff(p.choice_ptr) > 0)
    policy[rest] = p.choice_ptr[:-1][rest]
    policy[target] = -1
    return policy


def _policy_bounds(
    p: ChoiceModel, policy: np.ndarray, target, precision: float, max_seconds: float, max_sweeps: int | None = None
) -> Bounds:
    P = _policy_chain(p, policy)
    return chain_reach(P, target, precision, max(max_seconds, 0.0), max_sweeps)


def _policy_chain(p: ChoiceModel, policy: np.ndarray):
    import scipy.sparse as sp

    weights = np.zeros(p.n_choices)
    weights[policy[policy >= 0]] = 1.0
    w = weights[p.tr_choice] * p.tr_prob
    keep = w > 0
    rows = p.choice_state[p.tr_choice][keep]
    return sp.csr_matrix((w[keep], (rows, p.tr_dst[keep])), shape=(p.n_states, p.n_states))


_NOISE = 1e-14
"""Gains below this are not trusted in policy iteration's last rounds."""

RAISE_SWEEPS = 20_000
"""Gauss-Seidel sweeps allowed to raise a candidate upper bound to a pre-fixed point."""


def _policy_iteration(
    p: ChoiceModel, policy, own: Bounds, target, one, maybe, units: _Units, precision: float, deadline: float
):
    """Improve ``policy`` where a choice is better by more than the evaluation error,
    then certify an upper bound on Pmax from its values. Returns ``(policy, its
    bounds, upper bound or None)``.
    """
    M = _matrix(p)
    cs = p.choice_state
    strict = True
    for _ in range(100):
        x = own.value
        q = M @ x
        # First a gain counts only beyond the certified error of the values it compares
        # (per state: most values are exact to 1e-17, a few of a drifting chain only to
        # 1e-12); once nothing passes that, gains beyond 1e-14 (the solve's actual error
        # is a few 1e-15) count, and a switch is kept only if no value falls by more
        # than that (true improvements never lower a value).
        err = own.upper - own.lower
        noise = M @ err + err[cs] + 4e-16 if strict else _NOISE
        better = (q - x[cs] > noise) & maybe[cs]
        if not better.any():
            if not strict:
                break
            strict = False
            continue
        if time.monotonic() > deadline:
            break
        score = np.where(better, q, -np.inf)
        pick = np.flatnonzero(better & (score >= _state_max(p, score)[cs]))
        first = np.unique(cs[pick], return_index=True)[1]
        candidate = policy.copy()
        candidate[cs[pick[first]]] = pick[first]
        evaluated = _policy_bounds(p, candidate, target, precision, deadline - time.monotonic(), _QUICK_SWEEPS)
        if evaluated.precision > max(own.precision, precision):
            break  # its chain is ill-conditioned: keep the policy whose values are certified
        if not strict and np.any(evaluated.value[maybe] < own.value[maybe] - _NOISE):
            break  # a switch on rounding noise: keep the policy
        policy, own = candidate, evaluated
    upper = _certify_upper(p, own, one, maybe, units, precision, deadline)
    return policy, own, upper


def _certify_upper(p: ChoiceModel, own: Bounds, one, maybe, units: _Units, precision: float, deadline: float):
    """An upper bound on Pmax just above the policy's values, proved to be a pre-fixed
    point of the Bellman operator, or None.

    The candidate ``own.upper + precision / 4`` is made constant on *groups* and raised
    by Gauss-Seidel sweeps (:func:`~deepqsq.exact.iterate.raise_unit_sweeps`); None
    where the raising does not end within :data:`RAISE_SWEEPS` sweeps. Groups are
    first the collapsed end components of the undecided states (single states
    otherwise); if that fails, the strongly connected sets of
    near-tie choices between states of nearly equal value are merged in, which is
    sound for any grouping but looser.
    """
    model = (p.choice_ptr, p.tr_ptr, p.tr_dst, p.tr_prob.astype(np.float64))
    for loose in (False, True):
        groups = _groups(p, own, maybe, units, precision, loose)
        ptr, members, _ = groups
        u = np.where(one, 1.0, 0.0)
        u[maybe] = own.upper[maybe] + precision / 4
        u[members] = np.repeat(np.maximum.reduceat(u[members], ptr[:-1]), np.diff(ptr))
        u = np.minimum(u, 1.0)
        for _ in range(RAISE_SWEEPS // _SWEEPS_PER_CALL):
            _, verified = raise_unit_sweeps(*groups, *model, u, _SWEEPS_PER_CALL)
            if verified:
                return u
            if float(np.max(u[maybe] - own.lower[maybe])) > 2.0 * precision or time.monotonic() > deadline:
                break
    return None


def _groups(p: ChoiceModel, own: Bounds, maybe, units: _Units, precision: float, loose: bool):
    """CSR ``(ptr, members, unit_of)`` of the groups on which a candidate upper bound is
    constant: the collapsed end components of ``units`` (single states otherwise) and,
    if ``loose``, the near-tie sets described in :func:`_certify_upper` merged in.
    """
    states = units.states
    label = np.full(p.n_states, -1, dtype=np.int64)
    label[states] = np.repeat(np.arange(len(units.ptr) - 1), np.diff(units.ptr))
    if loose:
        cs, tc = p.choice_state, p.tr_choice
        x = own.value
        gain = _matrix(p) @ x - x[cs]
        tie = ((gain >= -precision / 10) & maybe[cs])[tc] & maybe[p.tr_dst]
        tie &= np.abs(x[p.tr_dst] - x[cs[tc]]) <= precision / 10
        # Every end component stays inside one group: the units' own links count.
        same = maybe[p.tr_dst] & maybe[cs[tc]] & (label[p.tr_dst] == label[cs[tc]])
        link = tie | same
        _, scc = strongly_connected(p.n_states, cs[tc][link], p.tr_dst[link])
        label = np.where(maybe, scc, -1)
    order = np.argsort(label[states], kind="stable")
    members = states[order]
    lab = label[members]
    ptr = np.r_[np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]]), len(members)].astype(np.int64)
    unit_of = np.full(p.n_states, -1, dtype=np.int64)
    unit_of[members] = np.repeat(np.arange(len(ptr) - 1), np.diff(ptr))
    return ptr, members.astype(np.int64), unit_of


def mec_policy(p, mecs: EndComponents) -> np.ndarray:
    """Inside accepting MECs, a choice per state that stays in the MEC and moves
    towards a choice with an accepting transition (so accepting transitions recur
    with probability 1). -1 elsewhere.
    """
    cs, tc = p.choice_state, p.tr_choice
    in_target = mecs.target
    ok = mecs.choice_in & in_target[cs]
    # Per state, the staying choice most likely to take an accepting transition.
    acc_mass = np.bincount(tc, weights=p.tr_prob * p.tr_acc, minlength=p.n_choices)
    idx = np.flatnonzero(ok & (acc_mass > 0))
    order = np.lexsort((-acc_mass[idx], cs[idx]))
    idx = idx[order]
    first = np.ones(len(idx), dtype=bool)
    first[1:] = cs[idx[1:]] != cs[idx[:-1]]
    policy = np.full(p.n_states, -1, dtype=np.int64)
    policy[cs[idx[first]]] = idx[first]
    return attractor(p, ok, policy >= 0, in_target & (policy < 0), policy)


# ------------------------------------------------------------------ Markov chains
def chain_matrix(p, policy: np.ndarray):
    """The Markov chain of a policy.

    Args:
        policy: Either int ``(n,)`` choice indices (-1: the state has no outgoing
            edge in the chain), or float ``(n_choices,)``
            probabilities of each choice (summing to 1 per state).

    Returns:
        ``(P, acc, rnd)``: scipy CSR ``(n, n)`` transition matrix and CSR matrices of
        the probability of an accepting / round-completing transition per edge.

    """
    import scipy.sparse as sp

    n = p.n_states
    policy = np.asarray(policy)
    if policy.dtype.kind in "iu":
        weights = np.zeros(p.n_choices)
        weights[policy[policy >= 0]] = 1.0
    else:
        weights = policy
    w = weights[p.tr_choice] * p.tr_prob
    rows = p.choice_state[p.tr_choice]
    P = sp.csr_matrix((w, (rows, p.tr_dst)), shape=(n, n))
    acc = sp.csr_matrix((w * p.tr_acc, (rows, p.tr_dst)), shape=(n, n))
    rnd = sp.csr_matrix((w * p.tr_round, (rows, p.tr_dst)), shape=(n, n))
    return P, acc, rnd


def accepting_bsccs(P, acc) -> np.ndarray:
    """bool ``(n,)``: states in bottom SCCs of the chain that hold an accepting edge."""
    n = P.shape[0]
    coo = P.tocoo()
    pos = coo.data > 0
    src, dst = coo.row[pos], coo.col[pos]
    count, labels = strongly_connected(n, src, dst)
    leaves = np.zeros(count, dtype=bool)
    leaves[labels[src[labels[src] != labels[dst]]]] = True
    bottom = ~leaves
    a = acc.tocoo()
    apos = a.data > 0
    has_acc = np.zeros(count, dtype=bool)
    inner = labels[a.row[apos]] == labels[a.col[apos]]
    has_acc[labels[a.row[apos][inner]]] = True
    return (bottom & has_acc)[labels]


@dataclass(frozen=True, eq=False)
class _Chain:
    """A Markov chain as a one-choice-per-state model (for the shared kernels)."""

    choice_ptr: np.ndarray
    tr_ptr: np.ndarray
    tr_dst: np.ndarray
    tr_prob: np.ndarray

    @property
    def n_states(self) -> int:
        return len(self.choice_ptr) - 1

    @property
    def n_choices(self) -> int:
        return len(self.tr_ptr) - 1

    @property
    def choice_state(self) -> np.ndarray:
        return np.arange(self.n_states)

    @property
    def tr_choice(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_choices), np.diff(self.tr_ptr))


def chain_reach(
    P,
    target: np.ndarray,
    precision: float = DEFAULT_PRECISION,
    max_seconds: float = MAX_SECONDS,
    max_sweeps: int | None = None,
) -> Bounds:
    """Sound bounds on the probability of reaching ``target`` in the chain ``P``.

    ``target`` states are absorbing. Graph analysis gives exactly 0 (``target``
    unreachable) and exactly 1 (no state that cannot reach ``target`` is reachable
    without passing ``target``); every other state is transient. There a sparse LU
    solve gives ``x`` and the expected steps ``t`` to leave them; with ``eta`` twice
    the largest residual, ``x - eta t`` is a post-fixed point of the chain's operator
    (a lower bound) and ``x + eta t`` a pre-fixed point (an upper bound, the operator
    being a contraction on transient states); both properties are checked
    numerically before they are used. Where the bounds are wider than
    ``2 * precision`` (ill-conditioned chains, whose absorption times are
    astronomical), interval iteration narrows them from there.

    Args:
        P: scipy sparse ``(n, n)``: row-stochastic on non-target states.
        target: bool ``(n,)``.

    """
    import scipy.sparse as sp

    P = sp.csr_matrix(P)
    P.eliminate_zeros()
    n = P.shape[0]
    rows = np.repeat(np.arange(n), np.diff(P.indptr))
    live = ~target[rows]
    src, dst = rows[live], P.indices[live]
    can = backward_reachable(n, src, dst, target)
    one = ~backward_reachable(n, src, dst, ~can)
    maybe = can & ~one
    lo = one.astype(np.float64)
    hi = (one | maybe).astype(np.float64)
    if not maybe.any():
        return Bounds(lower=lo, upper=hi, method="graph")
    # Self-loops of the transient states removed, their rows divided by the other
    # probabilities' sum (not 1 - P(x, x)): the same solution (for the chain whose rows
    # are divided by their sums), with absorption times counted in moves, so that a
    # state that stays put with probability 1 - 1e-10 does not widen the bounds 1e10-fold.
    loop = (rows == P.indices) & maybe[rows]
    off = np.bincount(rows[~loop], weights=P.data[~loop], minlength=n)
    data = np.where(maybe[rows], P.data / np.where(off > 0, off, 1.0)[rows], P.data)
    data[loop] = 0.0
    P = sp.csr_matrix((data, P.indices, P.indptr), shape=P.shape)
    P.eliminate_zeros()
    idx = np.flatnonzero(maybe)
    sub = P[idx]
    Q = sub[:, idx].tocsr()
    b = np.asarray(sub[:, np.flatnonzero(one)].sum(axis=1)).ravel()
    certified = _certified_solve(Q, b)
    method = "certified LU"
    if certified is not None:
        lo[idx], hi[idx] = certified
    if certified is None or float(np.max(hi[idx] - lo[idx])) > 2.0 * precision:
        chain = _Chain(np.arange(n + 1, dtype=np.int64), P.indptr.astype(np.int64), P.indices.astype(np.int64), P.data)
        sweeps = _iterate(chain, _units(chain, maybe, one), lo, hi, precision, max_seconds, max_sweeps)
        return Bounds(lower=lo, upper=hi, method="interval iteration", sweeps=sweeps)
    return Bounds(lower=lo, upper=hi, method=method)


def _certified_solve(Q, b: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Bounds ``(l, u)`` on the solution of ``x = b + Q x`` (``Q`` transient), each
    verified numerically as a post-/pre-fixed point; None if the solve or the check fails.

    The LU factors are computed once in double precision; the solution and the
    expected absorption times ``t`` are refined with residuals in extended precision
    (``np.longdouble``), so that ``eta`` (twice the largest residual) is small and the
    bounds ``x -/+ eta t`` are tight even for chains with long absorption times. The
    bounds are rounded outwards to float64.
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    m = Q.shape[0]
    A = (sp.identity(m, format="csc") - Q.tocsc()).tocsc()
    try:
        lu = spla.splu(A)
    except (RuntimeError, ValueError):
        return None
    ld = np.longdouble
    Ql = Q.astype(ld)

    def solve(rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rhs_l = rhs.astype(ld)
        x = lu.solve(rhs).astype(ld)
        for _ in range(_REFINEMENTS):
            r = rhs_l + Ql @ x - x
            x = x + lu.solve(r.astype(np.float64))
        return x, rhs_l + Ql @ x - x

    x, r = solve(b)
    t, r_t = solve(np.ones(m))
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t)) and np.all(t >= 1.0 - 1e-9)):
        return None
    if float(np.max(np.abs(r_t))) > 0.25:
        return None
    eta = 2.0 * np.max(np.abs(r)) + 16 * np.finfo(ld).eps
    low = np.maximum(x - eta * t, ld(0))
    high = np.minimum(x + eta * t, ld(1))
    bl = b.astype(ld)
    # The certificate: the operator raises the lower bound and lowers the upper bound.
    if not (np.all(bl + Ql @ low >= low) and np.all(bl + Ql @ high <= high)):
        return None
    low64, high64 = low.astype(np.float64), high.astype(np.float64)
    low64 = np.where(low64 > low, np.nextafter(low64, -np.inf), low64)
    high64 = np.where(high64 < high, np.nextafter(high64, np.inf), high64)
    return np.maximum(low64, 0.0), np.minimum(high64, 1.0)


_REFINEMENTS = 3
"""Iterative-refinement steps of the LU solution (residuals in extended precision)."""
