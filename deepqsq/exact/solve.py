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

from deepqsq.exact.attractor import ChoiceModel, ChoiceTables, attractor
from deepqsq.exact.certify import chain_bounds, max_reach_bounds, quotient
from deepqsq.exact.iterate import interval_sweeps, prob1_max_kernel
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
        """The guaranteed absolute error of :attr:`value`: its largest distance to
        either bound (``(upper - lower) / 2`` up to the midpoint's rounding).
        """
        return spread(self.lower, self.upper, self.value)


def spread(lower: np.ndarray, upper: np.ndarray, value: np.ndarray) -> float:
    """``max(upper - value, value - lower)``: how far ``value`` can be from anything in
    ``[lower, upper]`` (rounded up, so that it is a bound).
    """
    if not len(value):
        return 0.0
    d = float(max(np.max(upper - value), np.max(value - lower), 0.0))
    return float(np.nextafter(d, np.inf)) if d > 0 else 0.0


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

    def unit_of(self, n: int) -> np.ndarray:
        """int64 ``(n,)``: the unit of each undecided state, -1 elsewhere."""
        out = np.full(n, -1, dtype=np.int64)
        out[self.states] = np.repeat(np.arange(len(self.ptr) - 1), np.diff(self.ptr))
        return out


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
    args = (units.unit_of(p.n_states), p.choice_ptr, p.tr_ptr, p.tr_dst, p.tr_prob.astype(np.float64), units.exit_ok)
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
"""Interval iteration runs this many sweeps before certified policy iteration takes
over (the upper bound of interval iteration can stall for 10^15 sweeps on models where
some policies drift, e.g. frozen lakes)."""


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
       :data:`ITERATION_FIRST_SWEEPS` sweeps; the policy takes choices that justify the
       lower bound, towards ``target``.
    3. If the bounds are still wider than ``2 * precision``: policy iteration on the
       quotient of the undecided states (their end components collapsed) with values
       in double-double, and an upper bound proved to be a pre-fixed point of the
       Bellman operator (:func:`deepqsq.exact.certify.max_reach_bounds`); the policy
       is the optimal one found, realised in the product. If that fails, interval
       iteration goes on until ``max_seconds``.

    The returned policy's own value is bounded by :func:`chain_reach` on its chain.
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
    if units is not None and float(np.max(hi - lo)) > 2.0 * precision:
        found = _certified(p, units, one, lo, deadline, precision)
        if found is not None:
            lower, upper, choice = found
            lo, hi = np.maximum(lo, lower), np.minimum(hi, upper)
            policy = _realise(p, units, choice, policy)
            method = "policy iteration, certified"
        elif time.monotonic() < deadline:
            sweeps += _iterate(p, units, lo, hi, precision, deadline - time.monotonic())
    own = _policy_bounds(p, policy, target, precision, max(deadline - time.monotonic(), 0.0))
    lo = np.maximum(lo, own.lower)
    return Reach(bounds=Bounds(lower=lo, upper=hi, method=method, sweeps=sweeps), policy=policy, policy_bounds=own)


def _certified(p: ChoiceModel, units: _Units, one: np.ndarray, lo: np.ndarray, deadline: float, precision: float):
    """Certified ``(lower, upper, exit choice per unit)`` per state (on settled states
    0 and 1, which the caller's bounds already hold), or None.
    """
    node_of = units.unit_of(p.n_states)
    q = quotient(p.choice_state, p.tr_ptr, p.tr_dst, p.tr_prob.astype(np.float64), node_of, one.astype(float))
    first = np.zeros(q.n_nodes)
    first[node_of[units.states]] = lo[units.states]
    found = max_reach_bounds(q, first, deadline, precision / 2)
    if found is None:
        return None
    inside = node_of >= 0
    lower = np.where(inside, found.lower[np.maximum(node_of, 0)], 0.0)
    upper = np.where(inside, found.upper[np.maximum(node_of, 0)], 1.0)
    return lower, upper, q.exits[found.evaluation.sigma]


def _realise(p: ChoiceModel, units: _Units, choice: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """The product policy of a quotient policy: each unit's exit choice at its state,
    and in a collapsed end component, moves inside it towards that state (attractor).
    """
    out = policy.copy()
    owner = p.choice_state[choice]
    out[owner] = choice
    members = np.zeros(p.n_states, dtype=bool)
    members[units.states] = True
    exits = np.zeros(p.n_states, dtype=bool)
    exits[owner] = True
    todo = members & ~exits
    if todo.any():
        inner = attractor(p, units.inner, exits, todo)
        out[todo] = inner[todo]
    return out


def _justified_policy(p: ChoiceModel, lo: np.ndarray, target, one, maybe, units: _Units | None) -> np.ndarray:
    """In ``one`` a choice that stays in ``one`` towards ``target``; in ``maybe`` a
    choice whose value under ``lo`` is at least ``lo`` (or one inside a collapsed
    end component), towards ``target``; elsewhere the first choice.
    """
    cs, tc = p.choice_state, p.tr_choice
    # Conditional values: moves back into the unit (self-loops included) left out and
    # the rest divided by its probability, as the model's rows are divided by their sums.
    unit_of = units.unit_of(p.n_states) if units is not None else np.full(p.n_states, -1, dtype=np.int64)
    owner = np.where(unit_of[cs[tc]] >= 0, unit_of[cs[tc]], -2 - cs[tc])
    dest = np.where(unit_of[p.tr_dst] >= 0, unit_of[p.tr_dst], -2 - p.tr_dst)
    out = owner != dest
    mass = np.bincount(tc[out], weights=p.tr_prob[out], minlength=p.n_choices)
    q_lo = np.bincount(tc[out], weights=p.tr_prob[out] * lo[p.tr_dst[out]], minlength=p.n_choices)
    q_lo = np.where(mass > 0, q_lo / np.where(mass > 0, mass, 1.0), -np.inf)
    allowed = np.where(one[cs], _stays(p, one), q_lo >= lo[cs] - 1e-12)
    if units is not None:
        allowed |= units.inner
    policy = attractor(p, allowed, target, (one | maybe) & ~target)
    rest = (policy < 0) & ~target & (np.diff(p.choice_ptr) > 0)
    policy[rest] = p.choice_ptr[:-1][rest]
    policy[target] = -1
    return policy


def _policy_bounds(p: ChoiceModel, policy: np.ndarray, target, precision: float, max_seconds: float) -> Bounds:
    P = _policy_chain(p, policy)
    return chain_reach(P, target, precision, max(max_seconds, 0.0))


def _policy_chain(p: ChoiceModel, policy: np.ndarray):
    rows, cols, w, _ = chain_entries(p, policy)
    return csr_entries(rows, cols, w, (p.n_states, p.n_states))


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
def chain_entries(p, policy: np.ndarray, normalise: bool = False) -> tuple:
    """The transitions of a policy's chain, one per product transition with positive
    weight: ``(rows, cols, probabilities, index of the product transition)``.

    ``policy`` is as for :func:`chain_matrix`. A deterministic policy's entries are the
    model's probabilities as stored (the solvers divide rows by their sums exactly);
    for a stochastic policy, or with ``normalise``, each choice's row is divided by its
    own sum first (where it is not exactly 1) and weighted, in float64.
    """
    policy = np.asarray(policy)
    deterministic = policy.dtype.kind in "iu"
    if deterministic:
        weights = np.zeros(p.n_choices)
        weights[policy[policy >= 0]] = 1.0
    else:
        weights = policy
    w = weights[p.tr_choice] * p.tr_prob
    if normalise or not deterministic:
        # Each choice's row divided by its own sum before the choices are mixed.
        total = np.bincount(p.tr_choice, weights=p.tr_prob, minlength=p.n_choices)
        share = weights / np.where(total > 0, total, 1.0)
        w = np.where(total[p.tr_choice] == 1.0, w, share[p.tr_choice] * p.tr_prob)
    keep = np.flatnonzero(w > 0)
    return p.choice_state[p.tr_choice[keep]], p.tr_dst[keep], w[keep], keep


def csr_entries(rows: np.ndarray, cols: np.ndarray, values: np.ndarray, shape: tuple[int, int]):
    """A scipy CSR matrix that keeps repeated ``(row, col)`` entries apart.

    scipy's ``(data, (row, col))`` constructor adds them up in float64, which rounds:
    the chain that is certified would then differ from the model in the last bit (a
    state with two transitions into the collapsed violation sink, say).
    """
    import scipy.sparse as sp

    order = np.argsort(rows, kind="stable")
    indptr = np.r_[0, np.cumsum(np.bincount(rows, minlength=shape[0]))].astype(np.int64)
    return sp.csr_matrix((values[order], cols[order].astype(np.int64), indptr), shape=shape)


def chain_matrix(p, policy: np.ndarray):
    """The Markov chain of a policy.

    Args:
        policy: Either int ``(n,)`` choice indices (-1: the state has no outgoing
            edge in the chain), or float ``(n_choices,)``
            probabilities of each choice (summing to 1 per state).

    Returns:
        ``(P, acc, rnd)``: scipy CSR ``(n, n)`` transition matrix and CSR matrices of
        the probability of an accepting / round-completing transition per edge; one
        entry per product transition (repeated ``(row, col)`` pairs are kept apart,
        not added up). For a stochastic policy an entry is the float64 product of the
        choice's weight and the transition's probability divided by the choice's row sum.

    """
    n = p.n_states
    rows, cols, w, t = chain_entries(p, policy)
    P = csr_entries(rows, cols, w, (n, n))
    acc = csr_entries(rows, cols, w * p.tr_acc[t], (n, n))
    rnd = csr_entries(rows, cols, w * p.tr_round[t], (n, n))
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
    without passing ``target``); every other state is transient. There the values
    come in double-double from a refined sparse LU solve; with ``t`` the expected
    moves to leave them and ``eta`` above the residual, ``x - eta t`` is a post-fixed
    point of the chain's operator (a lower bound) and ``x + eta t`` a pre-fixed point
    (an upper bound, the operator being a contraction on transient states); both are
    checked exactly (:mod:`deepqsq.exact.certify`). Where the bounds are wider than
    ``2 * precision`` (chains whose absorption takes beyond about 10^15 moves),
    interval iteration (rounded outwards) narrows them from there.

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
    node_of = np.full(n, -1, dtype=np.int64)
    idx = np.flatnonzero(maybe)
    node_of[idx] = np.arange(len(idx))
    q = quotient(np.arange(n), P.indptr.astype(np.int64), P.indices.astype(np.int64), P.data, node_of, lo)
    certified = chain_bounds(q)
    if certified is not None:
        lo[idx], hi[idx] = certified.lower, certified.upper
        if float(np.max(hi[idx] - lo[idx])) <= 2.0 * precision:
            return Bounds(lower=lo, upper=hi, method="certified LU")
    # Interval iteration leaves out self-loops and divides by the other probabilities
    # itself (moves, not steps), rounding outwards.
    chain = ChoiceTables.chain(P)
    sweeps = _iterate(chain, _units(chain, maybe, one), lo, hi, precision, max_seconds, max_sweeps)
    return Bounds(lower=lo, upper=hi, method="interval iteration", sweeps=sweeps)
