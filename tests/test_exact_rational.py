"""The exact evaluator against rational truth (issue 30).

Truth is computed in :class:`fractions.Fraction` from the product's own float64 arrays
(converted exactly) by the independent oracles of ``tests/rational_oracles.py``. The
models are stiff (probabilities from 2**-40 to 1 - 2**-40, near end components that
stay put with probability 1 - 2**-40, drifting ladders) and dyadic, so the evaluator's
float64 model (row sums, policy weights times probabilities) is exactly the rational
model: a disagreement beyond a guarantee is the evaluator's error, not a difference
of models.

Guarantees checked:

* ``horizon_metrics``: ``p_safe`` within ``H * 1e-15`` and ``expected_rounds`` within
  ``H * 1e-15`` per round expected (at least one), from the initial distribution and
  per start state; ``p_round_before_violation`` within ``precision`` (``<= 1e-9``).
* ``pmax``: ``lower <= Pmax <= upper`` and ``lower <= value of res.policy <= upper``
  per product state, exactly; ``policy_satisfaction`` of that policy and of random
  stochastic ones within its precision, and its chain's certified bounds around the
  truth, exactly.
* the double-double ``excess`` kernel's rounding bound, and the exact pre-fixed-point
  check of the certificates (a vector below Pmax anywhere is never accepted).

Three roundings once lay outside the reported precision and are kept as regression
tests at the end: values are the midpoint ``(lower + upper) / 2`` rounded to float64,
so the precision is the value's largest distance to either bound, not ``(upper -
lower) / 2`` (``test_midpoint_rounding_*``); the figure from the initial distribution is
a float64 dot product whose rounding the precision covers (``test_average_rounding_pmax``);
and interval iteration rounds outwards and divides rows by their sums
(``test_interval_iteration_rounding_pmax``, decimal rows). The sweeping tests allow
per state ``precision + ulp(value) / 2`` (what containment in the bounds implies), and
from the initial distribution that averaged plus the dot product's rounding bound; the
bounds themselves (``lower``, ``upper``) are checked without any slack.
"""

from __future__ import annotations

import time
import warnings
from fractions import Fraction
from functools import cache

import numpy as np
import pytest
import rational_oracles as ro

from deepqsq.exact import build_product, horizon_metrics, pmax, policy_satisfaction
from deepqsq.exact.certify import _check, chain_bounds, max_reach_bounds, quotient
from deepqsq.exact.dd import EPS, excess
from deepqsq.exact.evaluate import choice_weights
from deepqsq.exact.solve import accepting_bsccs, chain_matrix, chain_reach
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product import Task

FORMULAS = ("GF a & G !c", "GF(a & F b) & G !c", "(F a) & G !c", "GF a & GF b & G !c", "FG a | GF b")


def fr(x) -> Fraction:
    return Fraction(float(x))


def half_ulp(v) -> Fraction:
    return fr(np.spacing(abs(float(v)))) / 2


def average_tol(p, per_state, precision) -> Fraction:
    """What the value from the initial distribution (``initial @ per_state`` in float64)
    may be off by, given per-state values within ``precision + ulp / 2``: those errors
    averaged, plus the dot product's own rounding (``gamma_n * sum |w v|``).
    """
    init = p.model.initial
    used = [s for s in range(len(init)) if init[s] > 0 and p.start[s] >= 0]
    k = len(used)
    gamma = k * fr(EPS) / (1 - k * fr(EPS))
    spread = sum((fr(init[s]) * (fr(precision) + half_ulp(per_state[s])) for s in used), Fraction(0))
    return spread + gamma * sum((fr(init[s]) * abs(fr(per_state[s])) for s in used), Fraction(0))


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


# ------------------------------------------------------------------ horizon metrics
N_HORIZON = 14


@cache
def horizon_case(i: int):
    """Model ``i``: a stiff dyadic MDP, a formula, a horizon and two stochastic policies."""
    rng = np.random.default_rng(3000 + i)
    n, A = int(rng.integers(4, 13)), int(rng.integers(2, 4))
    model = ro.stiff_mdp(rng, n, A, label_p=(0.5, 0.4, 0.3), near_loop=0.3)
    formula = FORMULAS[i % len(FORMULAS)]
    p = build_product(model, Task.make(formula))
    horizon = int(rng.integers(5, 41))
    policies = [ro.dyadic_policy(rng, p), ro.dyadic_policy(rng, p, tiny=False)]
    return p, formula, horizon, policies


def _horizon_errors(p, hm, truth, horizon):
    """Per metric, the largest |deepqsq - truth| over start states and the initial
    distribution, and whether each is within its guarantee.
    """
    out = {}
    for key, per, init, tol in (
        ("p_safe", hm.p_safe_per_state, hm.p_safe, lambda t: horizon * Fraction(1, 10**15)),
        (
            "expected_rounds",
            hm.expected_rounds_per_state,
            hm.expected_rounds,
            lambda t: horizon * Fraction(1, 10**15) * max(1, t),
        ),
        (
            "p_round_before_violation",
            hm.p_round_before_violation_per_state,
            hm.p_round_before_violation,
            lambda t: fr(hm.precision),
        ),
    ):
        exact_per, exact_init = ro.per_start(p, truth[key])
        pairs = list(zip(per, exact_per))
        first = key == "p_round_before_violation"
        errs = [abs(fr(v) - t) for v, t in pairs]
        ok = all(e <= tol(t) + (half_ulp(v) if first else 0) for e, (v, t) in zip(errs, pairs))
        init_err = abs(fr(init) - exact_init)
        ok &= init_err <= (average_tol(p, per, hm.precision) if first else tol(exact_init))
        out[key] = (max(errs + [init_err]), ok)
    return out


@pytest.mark.parametrize("i", range(N_HORIZON))
def test_horizon_metrics_within_their_guarantees(i):
    p, formula, horizon, policies = horizon_case(i)
    assert ro.rows_sum_to_one(p)
    for policy in policies:
        hm = horizon_metrics(p, policy, horizon)
        truth = ro.horizon_truth(p, policy, horizon)
        # The oracle's backward pass agrees with its forward pass exactly.
        assert ro.per_start(p, truth["p_safe"])[1] == truth["forward_p_safe"]
        assert ro.per_start(p, truth["expected_rounds"])[1] == truth["forward_rounds"]
        assert hm.precision <= 1e-9
        errors = _horizon_errors(p, hm, truth, horizon)
        for key, (err, ok) in errors.items():
            assert ok, f"{formula}, H={horizon}: {key} off by {float(err):.3g}"


def test_horizon_cases_are_not_trivial():
    # The cases exercise every metric: values strictly between 0 and 1, rounds counted,
    # and p_round_before_violation needing a linear solve (not a graph answer).
    safe = rounds = first = 0
    for i in range(N_HORIZON):
        p, _, horizon, policies = horizon_case(i)
        truth = ro.horizon_truth(p, policies[0], horizon)
        live = ~p.violation
        safe += any(0 < truth["p_safe"][x] < 1 for x in np.flatnonzero(live))
        rounds += any(truth["expected_rounds"][x] > 1 for x in np.flatnonzero(live))
        first += any(0 < truth["p_round_before_violation"][x] < 1 for x in np.flatnonzero(live))
    assert safe >= N_HORIZON // 2 and rounds >= N_HORIZON // 2 and first >= N_HORIZON // 2


def test_horizon_oracle_catches_an_off_by_one_horizon():
    # The tolerances are tight enough to tell H from H + 1 (a wrong value is caught).
    caught = 0
    for i in range(N_HORIZON):
        p, _, horizon, policies = horizon_case(i)
        hm = horizon_metrics(p, policies[0], horizon)
        wrong = ro.horizon_truth(p, policies[0], horizon + 1)
        errors = _horizon_errors(p, hm, wrong, horizon)
        caught += not (errors["p_safe"][1] and errors["expected_rounds"][1])
    assert caught >= N_HORIZON - 2


def test_horizon_metrics_on_decimal_stiff_models():
    # 1e-9 beside 1 - 1e-9 as decimals (rows sum to 1 only up to rounding): the
    # finite-horizon metrics still hold their H * 1e-15 against the rows divided by
    # their sums, exactly.
    rng = np.random.default_rng(77)
    for i in range(6):
        model = ro.decimal_mdp(rng, int(rng.integers(4, 10)), int(rng.integers(2, 4)))
        p = build_product(model, Task.make(FORMULAS[i % len(FORMULAS)]))
        policy = ro.dyadic_policy(rng, p)
        horizon = int(rng.integers(5, 41))
        hm = horizon_metrics(p, policy, horizon)
        errors = _horizon_errors(p, hm, ro.horizon_truth(p, policy, horizon), horizon)
        assert errors["p_safe"][1] and errors["expected_rounds"][1], errors


# ---------------------------------------------------------------------------- Pmax
N_RANDOM_PMAX = 22


@cache
def pmax_models() -> tuple:
    """``(model, formula)``: stiff dyadic random MDPs whose exact Pmax is neither 0 nor 1
    somewhere (the first ``N_RANDOM_PMAX`` of a fixed stream), then hand-made near end
    components: drifting ladders and a slow gamble.
    """
    rng = np.random.default_rng(20240530)
    cases = []
    draws = 0
    while len(cases) < N_RANDOM_PMAX:
        draws += 1
        assert draws < 500
        n, A = int(rng.integers(4, 13)), int(rng.integers(2, 4))
        model = ro.stiff_mdp(rng, n, A, label_p=(0.5, 0.4, 0.3), near_loop=0.3)
        formula = FORMULAS[draws % len(FORMULAS)]
        truth = ro.pmax_truth(build_product(model, Task.make(formula)))
        if any(0 < t < 1 for t in truth):
            cases.append((model, formula))
    cases += [
        (ro.ladder_mdp(6, 40, 0.125), "(F a) & G !c"),
        (ro.ladder_mdp(8, 40, 0.5), "GF a & G !c"),
        (ro.ladder_mdp(10, 30, 0.25), "(F a) & G !c"),
        (ro.slow_gamble(3, 5), "(F a) & G !c"),
    ]
    return tuple(cases)


@cache
def pmax_case(i: int):
    model, formula = pmax_models()[i]
    p = build_product(model, Task.make(formula))
    rows = ro.exact_choices(p)
    res = _quiet(pmax, model, formula, product=p)
    return model, formula, p, rows, res, ro.pmax_truth(p, rows)


def _check_satisfaction(p, policy, rows, label):
    """policy_satisfaction against the exact value; its chain's certified bounds too."""
    truth = ro.satisfaction_truth(p, policy, rows)
    sat = policy_satisfaction(p, policy)
    assert sat.precision <= 1e-9, label
    for x, (v, t) in enumerate(zip(sat.values, truth)):
        assert abs(fr(v) - t) <= fr(sat.precision) + half_ulp(v), (label, x, float(v), float(t))
    per, init = ro.per_start(p, truth)
    assert all(abs(fr(v) - t) <= fr(sat.precision) + half_ulp(v) for v, t in zip(sat.per_state, per)), label
    assert abs(fr(sat.probability) - init) <= average_tol(p, sat.per_state, sat.precision), label
    # The bounds behind it (the same chain, bottom SCCs, solver): exact containment.
    P, acc, _ = chain_matrix(p, choice_weights(p, policy))
    bounds = chain_reach(P, accepting_bsccs(P, acc))
    assert all(fr(lo) <= t <= fr(hi) for lo, hi, t in zip(bounds.lower, bounds.upper, truth)), label
    return sat


N_PMAX = N_RANDOM_PMAX + 4


@pytest.mark.parametrize("i", range(N_PMAX))
def test_pmax_bounds_contain_rational_pmax(i):
    model, formula, p, rows, res, truth = pmax_case(i)
    label = f"case {i}: {formula} ({res.method})"
    assert ro.rows_sum_to_one(p)
    assert res.precision <= 1e-9, label
    for x, t in enumerate(truth):
        assert fr(res.lower[x]) <= t <= fr(res.upper[x]), (label, x, float(res.lower[x]), float(t))
        assert abs(fr(res.values[x]) - t) <= fr(res.precision) + half_ulp(res.values[x]), (label, x)
    per, init = ro.per_start(p, truth)
    for s, t in enumerate(per):
        assert abs(fr(res.per_state[s]) - t) <= fr(res.precision) + half_ulp(res.per_state[s]), (label, s)
    assert abs(fr(res.pmax) - init) <= average_tol(p, res.per_state, res.precision), label
    # The returned policy's own value lies in the same interval, exactly.
    own = ro.satisfaction_truth(p, res.policy, rows)
    for x, t in enumerate(own):
        assert fr(res.lower[x]) <= t <= fr(res.upper[x]), (label, "policy", x, float(res.lower[x]), float(t))


@pytest.mark.parametrize("i", range(N_PMAX))
def test_policy_satisfaction_within_precision(i):
    model, formula, p, rows, res, truth = pmax_case(i)
    _check_satisfaction(p, res.policy, rows, f"case {i}: optimal policy")
    rng = np.random.default_rng(500 + i)
    for k in range(2):
        _check_satisfaction(p, ro.dyadic_policy(rng, p), rows, f"case {i}: random policy {k}")


def test_methods_exercised():
    # The near end components push Pmax past interval iteration into certified policy
    # iteration, and the chains into the certified LU solve.
    pmax_methods, sat_methods = set(), set()
    for i in range(N_PMAX):
        _, _, p, _, res, _ = pmax_case(i)
        pmax_methods.add(res.method)
        sat_methods.add(policy_satisfaction(p, res.policy).method)
    assert {"policy iteration, certified", "interval iteration"} <= pmax_methods
    assert "certified LU" in sat_methods
    # (A slow gamble whose only drift is a self-loop is decided by interval iteration,
    # which counts moves, not steps.)
    hand_made = [pmax_case(i)[4].method for i in range(N_RANDOM_PMAX, N_PMAX)]
    assert hand_made.count("policy iteration, certified") >= 3, hand_made


def test_pmax_oracle_is_sharp():
    # Perturbing one tiny probability of a ladder by 2**-40 moves the exact Pmax by more
    # than the evaluator's precision: the containment checks above can fail.
    p0 = build_product(ro.ladder_mdp(6, 40, 0.125), Task.make("(F a) & G !c"))
    p1 = build_product(ro.ladder_mdp(6, 39, 0.125), Task.make("(F a) & G !c"))
    res = pmax(p0.model, p0.task, product=p0)
    t0, t1 = ro.pmax_truth(p0), ro.pmax_truth(p1)
    x = int(p0.start[0])
    assert fr(res.lower[x]) <= t0[x] <= fr(res.upper[x])
    assert not fr(res.lower[x]) <= t1[int(p1.start[0])] <= fr(res.upper[x])


# --------------------------------------------------------------- double-double kernel
def test_excess_error_bound():
    rng = np.random.default_rng(9)
    n, k = 40, 3000
    node_of = rng.integers(-1, 12, size=n).astype(np.int64)  # -1: settled
    vh = rng.random(n)
    vh[rng.random(n) < 0.2] = 0.0
    vh[rng.random(n) < 0.1] = 1.0
    vh[:4] = vh[4:8] + np.spacing(vh[4:8]) * rng.integers(-3, 4, size=4)  # near ties
    vh = np.clip(vh, 0.0, 1.0)
    vl = (rng.random(n) - 0.5) * np.spacing(vh)  # |vl| <= ulp(vh) / 2
    vl[vh == 0.0] = 0.0
    choice_state = rng.integers(0, n, size=k).astype(np.int64)
    sizes = rng.integers(1, 9, size=k)
    tr_ptr = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    tr_dst = rng.integers(0, n, size=int(tr_ptr[-1])).astype(np.int64)
    kind = rng.integers(0, 5, size=len(tr_dst))
    tr_prob = np.select(
        [kind == 0, kind == 1, kind == 2, kind == 3],
        [rng.random(len(tr_dst)), 2.0 ** -rng.integers(20, 60, size=len(tr_dst)), 1 - 2.0**-40, 1e-300],
        rng.random(len(tr_dst)) * 1e-12,
    )
    choices = np.arange(k, dtype=np.int64)
    value, error, mass = excess(choices, choice_state, node_of, tr_ptr, tr_dst, tr_prob, vh, vl)
    inexact = 0
    for c in range(k):
        x = choice_state[c]
        u = node_of[x]
        vx = fr(vh[x]) + fr(vl[x])
        exact, m, terms = Fraction(0), 0.0, 0
        for t in range(tr_ptr[c], tr_ptr[c + 1]):
            y = tr_dst[t]
            if u >= 0 and node_of[y] == u:
                continue
            d = fr(vh[y]) + fr(vl[y]) - vx
            exact += fr(tr_prob[t]) * d
            m += float(tr_prob[t])
            terms += 1
        off = abs(exact - fr(value[c]))
        assert off <= fr(error[c]), (c, float(off), float(error[c]))
        inexact += off > 0
        # Not absurdly loose: what the kernel promises is the final rounding (half an ulp of
        # the value), about 1e-30 of the terms' size sum P(c, y) (|v(y)| + |v(x)|), and
        # 1e-300 per term for underflow; 1e-29 of the probabilities' sum covers the middle.
        probs = sum((fr(tr_prob[t]) for t in range(tr_ptr[c], tr_ptr[c + 1])), Fraction(0))
        assert fr(error[c]) <= half_ulp(value[c]) + Fraction(1, 10**29) * probs + (terms + 2) * fr(1e-300), c
        assert mass[c] == m
    assert inexact > k // 4  # the values are rounded: the bound is what makes them sound


def test_excess_error_bound_catches_a_wrong_value():
    # The kernel's float64 value alone (error 0) would be wrong on this sum: the exact
    # excess differs from it, and only the error bound covers the difference.
    choice_state = np.array([0], dtype=np.int64)
    node_of = np.array([-1, -1, -1], dtype=np.int64)
    tr_ptr = np.array([0, 2], dtype=np.int64)
    tr_dst = np.array([1, 2], dtype=np.int64)
    tr_prob = np.array([1 / 3, 2 / 3])
    vh = np.array([0.1, 0.7, 0.3])
    vl = np.array([1e-18, -2e-17, 1e-18])
    value, error, _ = excess(np.array([0]), choice_state, node_of, tr_ptr, tr_dst, tr_prob, vh, vl)
    exact = sum(fr(tr_prob[i]) * (fr(vh[y]) + fr(vl[y]) - fr(vh[0]) - fr(vl[0])) for i, y in enumerate(tr_dst))
    assert exact != fr(value[0])
    assert abs(exact - fr(value[0])) <= fr(error[0])


# ------------------------------------------------------------ the pre-fixed-point check
def _just_below(t: Fraction) -> float:
    """The largest float64 strictly below ``t``."""
    f = float(t)
    return float(np.nextafter(f, -np.inf)) if fr(f) >= t else f


def _naive_accepts(q, u: np.ndarray) -> bool:
    """A float64 pre-fixed-point test with a few ulps of slack (what the exact check
    replaces): B_c(u)(x) <= u(x) + 4 ulp for every exit."""
    cs, tr_ptr, tr_dst, tr_prob = q.model
    v = q.base.copy()
    v[q.node_of >= 0] = u[q.node_of[q.node_of >= 0]]
    for c in q.exits:
        a, b = tr_ptr[c], tr_ptr[c + 1]
        if float(tr_prob[a:b] @ v[tr_dst[a:b]]) > v[cs[c]] + 4 * np.spacing(v[cs[c]]):
            return False
    return True


def test_exact_check_rejects_every_vector_below_pmax():
    """``certify._check`` (the proof that an upper bound is a pre-fixed point of the
    Bellman operator) on the undecided states of the Pmax cases, one node each: a
    certified upper bound passes, and the same vector with one node moved to just below
    the exact Pmax (and random perturbations of it that dip below Pmax) never does.
    """
    tested = naive_fooled = 0
    rng = np.random.default_rng(4)
    for i in range(N_PMAX):
        _, _, p, _, _, truth = pmax_case(i)
        undecided = [x for x, t in enumerate(truth) if 0 < t < 1]
        node_of = np.full(p.n_states, -1, dtype=np.int64)
        node_of[undecided] = np.arange(len(undecided))
        base = np.array([1.0 if t == 1 else 0.0 for t in truth])
        q = quotient(p.choice_state, p.tr_ptr, p.tr_dst, p.tr_prob, node_of, base)
        cert = max_reach_bounds(q, np.zeros(q.n_nodes), time.monotonic() + 30)
        zero = np.zeros(q.n_nodes)
        exact = [truth[x] for x in undecided]
        if cert is None or not _check(q, q.exits, cert.upper, zero, 1.0):
            continue  # (rounded per node, a certificate made on plateaus may not pass alone)
        tested += 1
        assert all(fr(u) >= t for u, t in zip(cert.upper, exact))
        for v in range(q.n_nodes):
            low = cert.upper.copy()
            low[v] = _just_below(exact[v])
            assert not _check(q, q.exits, low, zero, 1.0), (i, v)
            naive_fooled += _naive_accepts(q, low)
        for _ in range(30):
            shift = np.spacing(cert.upper) * rng.integers(-8, 3, size=q.n_nodes)
            shift *= 10.0 ** rng.integers(0, 12, size=q.n_nodes) * (rng.random(q.n_nodes) < 0.5)
            u = np.clip(cert.upper + shift, 0.0, 1.0)
            if _check(q, q.exits, u, zero, 1.0):
                assert all(fr(a) >= t for a, t in zip(u, exact)), (i, u)
    assert tested >= 10
    assert naive_fooled > 0  # a float test with slack would accept bounds below Pmax here


def test_exact_check_rejects_a_lower_bound_above_a_chain_value():
    """sign -1: a post-fixed point of a transient chain's operator lies below the chain's
    value. The certified lower bound of each policy chain passes; moved to just above
    the exact value at one node, it never does.
    """
    tested = 0
    for i in range(N_PMAX):
        _, _, p, rows, res, _ = pmax_case(i)
        for policy in (res.policy, ro.dyadic_policy(np.random.default_rng(i), p)):
            P, _, _ = ro.policy_chain(p, policy, rows)
            value = ro.reach(P, ro.accepting_bottom(P, ro.policy_chain(p, policy, rows)[1]))
            undecided = [x for x, t in enumerate(value) if 0 < t < 1]
            if not undecided:
                continue
            node_of = np.full(p.n_states, -1, dtype=np.int64)
            node_of[undecided] = np.arange(len(undecided))
            base = np.array([1.0 if t == 1 else 0.0 for t in value])
            tr_ptr = np.r_[0, np.cumsum([len(r) for r in P])].astype(np.int64)
            tr_dst = np.array([y for r in P for y in sorted(r)], dtype=np.int64)
            tr_prob = np.array([float(r[y]) for r in P for y in sorted(r)])
            assert all(fr(float(r[y])) == r[y] for r in P for y in r)  # the chain is float64-exact
            q = quotient(np.arange(p.n_states), tr_ptr, tr_dst, tr_prob, node_of, base)
            zero = np.zeros(q.n_nodes)
            cert = chain_bounds(q)
            if cert is None or not _check(q, q.exits, cert.lower, zero, -1.0):
                continue
            tested += 1
            exact = [value[x] for x in undecided]
            assert all(fr(lo) <= t <= fr(hi) for lo, hi, t in zip(cert.lower, cert.upper, exact))
            for v in range(q.n_nodes):
                high = cert.lower.copy()
                high[v] = -_just_below(-exact[v])  # the least float strictly above
                assert not _check(q, q.exits, high, zero, -1.0), (i, v)
    assert tested >= 10


# ---------------------------------------- roundings around the bounds (regressions)
def test_average_rounding_pmax():
    # Pmax 1, 1, 0 under 0.1, 0.2, 0.7: the average is taken with the distribution
    # divided by its sum (as rows are), exactly; the float64 dot product gave
    # 0.30000000000000004 with precision 0. The precision must cover the rounding.
    rows = [(0, 0, 0, 1.0), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    model = ExplicitMDP.from_transitions(["stay"], rows, [["a"], ["a"], ["c"]], [0.1, 0.2, 0.7])
    res = pmax(model, "GF a & G !c")
    assert res.method == "graph"
    assert list(res.per_state) == [1.0, 1.0, 0.0]
    exact = (fr(0.1) + fr(0.2)) / (fr(0.1) + fr(0.2) + fr(0.7))
    assert abs(fr(res.pmax) - exact) <= fr(res.precision) <= 1e-15


def test_midpoint_rounding_pmax():
    # With bounds one ulp apart around 1/3 the midpoint is an endpoint.
    model = ro.slow_gamble(1, 2)  # Pmax = 1/3 (slow)
    res = pmax(model, "(F a) & G !c")
    x = int(res.product.start[0])
    assert fr(res.lower[x]) <= Fraction(1, 3) <= fr(res.upper[x])
    assert abs(fr(res.pmax) - Fraction(1, 3)) <= fr(res.precision) <= 1e-15


def _third():
    """One action: to ``a`` w.p. 1/16, to ``c`` w.p. 1/8, stay otherwise (value 1/3)."""
    rows = [(0, 0, 1, 1 / 16), (0, 0, 2, 1 / 8), (0, 0, 0, 13 / 16), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    return ExplicitMDP.from_transitions(["go"], rows, [[], ["a"], ["c"]], 0)


def test_midpoint_rounding_policy_satisfaction():
    p = build_product(_third(), Task.make("(F a) & G !c"))
    sat = policy_satisfaction(p, np.zeros(p.n_states, dtype=np.int64))
    assert sat.method == "certified LU"
    assert abs(fr(sat.probability) - Fraction(1, 3)) <= fr(sat.precision)


def test_midpoint_rounding_round_before_violation():
    p = build_product(_third(), Task.make("GF a & G !c"))
    hm = horizon_metrics(p, np.zeros(p.n_states, dtype=np.int64), 10)
    truth = ro.horizon_truth(p, np.zeros(p.n_states, dtype=np.int64), 10)
    assert ro.per_start(p, truth["p_round_before_violation"])[1] == Fraction(1, 3)
    assert abs(fr(hm.p_round_before_violation) - Fraction(1, 3)) <= fr(hm.precision)


def test_interval_iteration_rounding_pmax():
    rows = [(0, 0, 1, 0.3), (0, 0, 2, 3e-7), (0, 0, 3, 0.6999997), (1, 0, 1, 1.0), (2, 0, 2, 1.0), (3, 0, 3, 1.0)]
    model = ExplicitMDP.from_transitions(["go"], rows, [[], ["c"], ["a"], ["a"]], 0)
    res = pmax(model, "GF a & G !c")
    assert res.method == "interval iteration"
    x = int(res.product.start[0])
    truth = ro.pmax_truth(res.product)[x]
    assert truth == (fr(3e-7) + fr(0.6999997)) / (fr(0.3) + fr(3e-7) + fr(0.6999997))
    assert fr(res.lower[x]) <= truth <= fr(res.upper[x])


# ------------------------------------------- counterexamples of a review (regressions)
def test_drifting_chain_interval_iteration_bound_holds():
    # After 200 round-to-nearest sweeps interval iteration's upper bound was 2.2e-14
    # below the exact value, and pmax kept it (min with the certificate).
    rows = [
        (0, 0, 0, 0.9999958163911832), (0, 0, 2, 1.2771266558892724e-06), (0, 0, 9, 2.9064821608894372e-06),
        (1, 0, 2, 1.0), (2, 0, 0, 0.3039611565228688), (2, 0, 6, 0.6960388434771313),
        (3, 0, 2, 0.9999573718866156), (3, 0, 5, 4.26281133843763e-05), (4, 0, 0, 0.9999999900929327),
        (4, 0, 2, 6.523706557844607e-14), (4, 0, 5, 9.907002003555918e-09), (5, 0, 3, 0.999999998805221),
        (5, 0, 10, 1.1947790276041879e-09), (6, 0, 2, 0.9999515064301163), (6, 0, 3, 4.841092607994211e-05),
        (6, 0, 5, 8.264380378727884e-08), (7, 0, 2, 0.9999943623191377), (7, 0, 5, 5.637680135257545e-06),
        (7, 0, 8, 7.269515096777488e-13), (8, 0, 0, 0.7079392303316787), (8, 0, 9, 0.2920607696683213),
        (9, 0, 9, 1.0), (10, 0, 10, 1.0),
    ]  # fmt: skip
    labels = [["b", "c"], ["b"], ["c"], ["a", "c"], ["a", "c"], ["b"], ["b"], [], ["a", "c"], ["a", "b"], ["c"]]
    model = ExplicitMDP.from_transitions(["a0"], rows, labels, 0, n_states=11)
    res = pmax(model, "F a")
    truth = ro.pmax_truth(res.product)
    for x, t in enumerate(truth):
        assert fr(res.lower[x]) <= t <= fr(res.upper[x]), (x, float(t), float(res.upper[x]))


def test_rows_summing_below_one_are_divided_by_their_sums():
    # Rows summing to 1 - 9e-10 (accepted): Pmax of the normalised model is 0.5; with
    # raw rows interval iteration gave 0.49999100 "± 3e-17" while the policy's own
    # certified value was 0.5.
    n = 20_000
    goal, fail = n, n + 1
    rows = [(0, 0, goal, 0.5), (0, 0, fail, 0.5), (goal, 0, goal, 1.0), (fail, 0, fail, 1.0)]
    rows += [(i, 0, i - 1, 1.0 - 9e-10) for i in range(1, n)]
    model = ExplicitMDP.from_transitions(["go"], rows, {goal: ["a"]}, n - 1, n_states=n + 2)
    res = pmax(model, "F a")
    sat = policy_satisfaction(res.product, res.policy)
    assert abs(res.pmax - 0.5) <= res.precision <= 1e-9
    assert abs(sat.probability - 0.5) <= sat.precision <= 1e-9


def test_chain_with_a_tiny_value_is_certified():
    # x -> target 6.7e-21, x -> fail 1: every eta passes, and the certificate must use
    # one (it once tried none and fell back to round-to-nearest iteration, whose lower
    # bound lay 4.5e-41 above the exact value).
    import scipy.sparse as sp

    from deepqsq.exact.solve import chain_reach

    a = 6.7326551858930876e-21
    P = sp.csr_matrix(np.array([[0.0, a, 1.0], [0, 1, 0], [0, 0, 1]]))
    res = chain_reach(P, np.array([False, True, False]))
    exact = Fraction(a) / (Fraction(a) + 1)
    assert res.method == "certified LU"
    assert fr(res.lower[0]) <= exact <= fr(res.upper[0])


def test_repeated_transitions_are_not_added_up_in_the_chain():
    # Two transitions into the collapsed violation sink: scipy's constructor added them
    # in float64, and the certified chain differed from the product in the last bit
    # (a lower bound 2e-18 above the exact value).
    a, b, c = 9.513482646676167e-05, 0.7728982733672191, 0.2270065918063142
    rows = [(0, 0, 1, a), (0, 0, 2, b), (0, 0, 3, c), (1, 0, 1, 1.0), (2, 0, 2, 1.0), (3, 0, 3, 1.0)]
    model = ExplicitMDP.from_transitions(["go"], rows, [[], ["c"], ["c"], ["a"]], 0, n_states=4)
    res = pmax(model, "(F a) & G !c")
    x = int(res.product.start[0])
    exact = Fraction(c) / (Fraction(a) + Fraction(b) + Fraction(c))
    assert fr(res.lower[x]) <= exact <= fr(res.upper[x])
    sat = policy_satisfaction(res.product, res.policy)
    assert abs(fr(sat.values[x]) - exact) <= fr(sat.precision)


def _uniform_policy(p) -> np.ndarray:
    pol = np.zeros((p.n_states, p.n_actions))
    for x in range(p.n_states):
        acts = [int(p.choice_action[c]) for c in range(p.choice_ptr[x], p.choice_ptr[x + 1]) if p.choice_action[c] >= 0]
        for a in acts:
            pol[x, a] = 1.0 / len(acts)
    return pol


def test_stochastic_policy_divides_each_row_by_its_own_sum():
    # a0 reaches the goal surely, a1's row (into a hole) sums to 1 - 9e-10: mixing the
    # raw rows first moved the value by 2e-10 against a precision of 1e-16.
    rows = [(0, 0, 1, 1.0), (0, 1, 2, 1 - 9e-10), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    model = ExplicitMDP.from_transitions(["a0", "a1"], rows, [[], ["a"], []], 0, n_states=3)
    p = build_product(model, Task.make("F a"))
    sat = policy_satisfaction(p, _uniform_policy(p))
    assert abs(fr(sat.probability) - Fraction(1, 2)) <= fr(sat.precision) <= 1e-15


def test_horizon_metrics_divide_rows_by_their_sums():
    # A two-cell loop whose row sums to 1 - 9e-10 and nothing to violate: p_safe fell
    # by 9e-10 per step with the raw rows.
    model = ExplicitMDP.from_transitions(["go"], [(0, 0, 1, 1 - 9e-10), (1, 0, 0, 1.0)], [[], ["a"]], 0, n_states=2)
    p = build_product(model, Task.make("GF a & G !c"))
    policy = np.zeros(p.n_states, dtype=np.int64)
    hm = horizon_metrics(p, policy, 40)
    truth = ro.horizon_truth(p, policy, 40)
    assert abs(fr(hm.p_safe) - ro.per_start(p, truth["p_safe"])[1]) <= 40e-15
    assert abs(fr(hm.expected_rounds) - ro.per_start(p, truth["expected_rounds"])[1]) <= 40e-15 * 20


def test_policy_choice_compares_rows_divided_by_their_sums():
    # a1 (0.5 / (1 - 9e-10)) beats a0 (0.4); compared on raw rows it was rejected and
    # pmax ended at precision 0.05 with a0.
    rows = [(0, 0, 1, 0.4), (0, 0, 2, 0.6), (0, 1, 1, 0.5), (0, 1, 2, 0.5 - 9e-10), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    model = ExplicitMDP.from_transitions(["a0", "a1"], rows, [[], ["a"], []], 0, n_states=3)
    res = pmax(model, "F a")
    assert res.precision <= 1e-15
    exact = Fraction(0.5) / (Fraction(0.5) + Fraction(0.5 - 9e-10))
    assert abs(fr(res.pmax) - exact) <= fr(res.precision)
