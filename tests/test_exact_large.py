"""Exact evaluation on large models where floating-point linear algebra fails.

Frozen lakes with sideways slips have policies that drift for 10^15 steps before they
reach anything; the linear systems of their chains are numerically meaningless. Before
the sound solver, ``pmax`` gave 0.0 for 1 on the 15 x 15 corner lake below, 0.0034 for 1
on a 20 x 20 random lake, and 0.022 for 1 on a 50 x 50 one. Every case here is checked
against oracles that share no code with ``deepqsq.exact``:

* ``TRAP_TASK`` (three goals, two kinds of trap) against an automaton-free product
  built by hand (goals seen x trap status) solved by value iteration from below, a
  sound lower bound (``oracles.trap_task_lower_bound``);
* recurrence tasks ``GF g0 & GF g1 & G !hole`` against the maximal reachability of the
  hole-free end components that hold both goals, found without any automaton
  (``oracles.recurrence_lower_bound``), and against Storm.

Storm is not an oracle for ``TRAP_TASK``: on a 10 x 10 random lake its default LTL
pipeline ran for more than ten minutes without an answer (measured while writing
these tests; on a 20 x 20 lake with 12% holes its policy iteration and LP return
0.80421 where the hand-built product gives 0.9323760). On the recurrence task it
agrees with both (to its default relative precision 1e-6).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import needs_stormpy
from oracles import recurrence_lower_bound, trap_task_lower_bound

from deepqsq.exact import build_product, horizon_metrics, pmax, policy_satisfaction
from deepqsq.exact.solve import chain_reach
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product import Task
from envs.grid.lake import TRAP_TASK, corner_lake, random_lake
from envs.grid.layout import GridLayout, grid_model


def corner_lake_prism(rows: int, cols: int, p1: str) -> str:
    """The corner lake as a PRISM program with actions n, e, s, w (n increases r),
    intended move ``p1``, each side ``(1 - p1) / 2``, blocked moves stay.
    """
    lines = ["mdp", f"const int M = {rows};", f"const int N = {cols};", f"const double p1 = {p1};"]
    lines.append("const double p2 = (1 - p1) / 2;")
    lines += [
        'label "g0" = (r=1 & c=N-2) | (r=M-2 & c=1);',
        'label "g1" = (r=0 & c=1) | (r=M-1 & c=N-1);',
        'label "g2" = r=2 & c=2;',
        'label "t0" = r=3 & (c=0 | c=2 | c=3);',
        'label "t1" = (r=0 & (c=2 | c=3)) | (r=3 & c=2) | (r=M-1 & c=0);',
        "module lake",
        "  r : [0..M-1] init M-1;",
        "  c : [0..N-1] init 0;",
    ]

    def move(dr: int, dc: int) -> str:
        if dr:
            return f"(r'=(r+{dr}>=0 & r+{dr}<M) ? r+{dr} : r)".replace("+-", "-")
        return f"(c'=(c+{dc}>=0 & c+{dc}<N) ? c+{dc} : c)".replace("+-", "-")

    for name, (dr, dc) in (("n", (1, 0)), ("e", (0, 1)), ("s", (-1, 0)), ("w", (0, -1))):
        lines.append(f"  [{name}] true -> p1 : {move(dr, dc)} + p2 : {move(dc, dr)} + p2 : {move(-dc, -dr)};")
    lines.append("endmodule")
    return "\n".join(lines) + "\n"


def lake(n: int, seed: int, holes: float) -> ExplicitMDP:
    return grid_model(GridLayout.parse(random_lake(n, n, seed=seed, hole_fraction=holes)), "sideways", 7 / 8)


@needs_stormpy
@pytest.mark.parametrize("p1", ["1/3", "7/8"])
def test_corner_lakes_give_one(tmp_path, p1):
    from deepqsq.models import prism

    for size in (6, 10, 15, 20, 30, 50):
        path = tmp_path / f"lake{size}.prism"
        path.write_text(corner_lake_prism(size, size, p1))
        model = prism.load(path)
        assert model.n_states == size * size
        res = pmax(model, TRAP_TASK)
        assert res.precision <= 1e-9, size
        assert res.pmax >= 1 - res.precision, size
        sat = policy_satisfaction(res.product, res.policy)
        assert sat.probability >= 1 - 1e-9 and sat.precision <= 1e-9, size


def test_corner_lake_layout_matches_the_prism_program():
    # The same lake from our layout notation: same value, no PRISM needed.
    res = pmax(grid_model(GridLayout.parse(corner_lake(30, 30)), "sideways", 7 / 8), TRAP_TASK)
    assert res.pmax >= 1 - res.precision and res.precision <= 1e-9


# (size, layout seed, hole fraction): the old solvers' wrong answers are marked. On
# the 12% lakes near-optimal choices drift among states of slightly different values
# for up to 10^12 moves; before the double-double certificates (docs/evaluation.md)
# they ended at precisions of 2.7e-4 to 0.5 after 60 s.
TRAP_CASES = [
    (10, 0, 0.12),
    (10, 1, 0.12),
    (20, 0, 0.12),
    (20, 1, 0.05),  # first solver: 0.0034 for 1
    (20, 2, 0.12),
    (30, 1, 0.12),
    (40, 2, 0.05),  # first solver: 0.99977 for 1
    (50, 0, 0.05),  # first solver: 0.022 for 1
    (50, 2, 0.05),  # first solver: 0.0010 for 1
]

# Frozen lakes with 12% holes, 20 to 50 cells a side, seeds 0-2 (those not above).
GENERATED_LAKES = [(n, seed, 0.12) for n in (20, 30, 40, 50) for seed in (0, 1, 2) if (n, seed, 0.12) not in TRAP_CASES]


def check_trap_task(n: int, seed: int, holes: float, iterations: int) -> None:
    model = lake(n, seed, holes)
    res = pmax(model, TRAP_TASK, warn=False)
    assert res.precision <= 1e-9, res.method
    lower, delta = trap_task_lower_bound(model, iterations=iterations, tol=1e-14)
    # The oracle's value is a sound lower bound: ours can never be below it ...
    assert res.pmax + res.precision >= lower - 1e-12
    # ... and where its iteration has converged it is the value, within our precision.
    if delta <= 1e-14:
        assert abs(res.pmax - lower) <= res.precision + 1e-8
    # The returned policy attains it.
    sat = policy_satisfaction(res.product, res.policy, warn=False)
    assert sat.precision <= 1e-9
    assert abs(sat.probability - res.pmax) <= res.precision + sat.precision


@pytest.mark.slow
@pytest.mark.parametrize("n, seed, holes", TRAP_CASES)
def test_trap_task_against_hand_built_product(n, seed, holes):
    check_trap_task(n, seed, holes, iterations=30_000)


@pytest.mark.slow
@pytest.mark.parametrize("n, seed, holes", GENERATED_LAKES)
def test_generated_lakes_certified(n, seed, holes):
    check_trap_task(n, seed, holes, iterations=5_000)


def random_cases(count: int, sizes, seed: int):
    rng = np.random.default_rng(seed)
    return [
        (int(rng.choice(sizes)), int(rng.integers(0, 1000)), float(rng.choice([0.03, 0.06, 0.1, 0.15])))
        for _ in range(count)
    ]


@pytest.mark.slow
@pytest.mark.parametrize("n, seed, holes", random_cases(10, [12, 25, 40, 60, 100], seed=10))
def test_random_lakes_trap_task_never_below_the_oracle(n, seed, holes):
    model = lake(n, seed, holes)
    res = pmax(model, TRAP_TASK, warn=False)
    assert res.precision <= 1e-9, res.method
    lower, _ = trap_task_lower_bound(model, iterations=2_000)
    assert res.pmax + res.precision >= lower - 1e-12


RECURRENCE = ["GF g0 & GF g1 & G !hole", "GF g0 & G !hole", "GF g0 & GF g1 & GF g2 & G !hole"]


@pytest.mark.slow
@pytest.mark.parametrize("n, seed, holes", random_cases(12, [10, 20, 50, 100], seed=11))
def test_random_lakes_recurrence_against_end_components(n, seed, holes):
    model = lake(n, seed, holes)
    for formula in RECURRENCE:
        goals = [g for g in ("g0", "g1", "g2") if f"GF {g}" in formula]
        res = pmax(model, formula, warn=False)
        assert res.precision <= 1e-9, formula
        lower, delta = recurrence_lower_bound(model, goals, iterations=20_000, tol=1e-14)
        assert res.pmax + res.precision >= lower - 1e-12, formula
        if delta <= 1e-14:
            assert abs(res.pmax - lower) <= res.precision + 1e-8, formula
        sat = policy_satisfaction(res.product, res.policy, warn=False)
        assert sat.precision <= 1e-9, formula
        assert abs(sat.probability - res.pmax) <= res.precision + sat.precision, formula


@needs_stormpy
@pytest.mark.parametrize("n, seed, holes", [(10, 1, 0.12), (20, 0, 0.05), (20, 3, 0.05), (10, 3, 0.12)])
def test_recurrence_agrees_with_storm(n, seed, holes):
    import tempfile

    import stormpy

    from deepqsq.models.prism import storm_formula
    from envs.grid.prism import layout_to_prism

    formula = RECURRENCE[0]
    layout = random_lake(n, n, seed=seed, hole_fraction=holes)
    with tempfile.NamedTemporaryFile("w", suffix=".prism", delete=False) as fh:
        fh.write(layout_to_prism(layout, "sideways", 7 / 8))
    program = stormpy.parse_prism_program(fh.name)
    props = stormpy.parse_properties(f"Pmax=? [ {storm_formula(formula)} ]", program)
    built = stormpy.build_model(program, props)
    storm = stormpy.model_checking(built, props[0]).get_value(built.initial_states[0])
    ours = pmax(grid_model(GridLayout.parse(layout), "sideways", 7 / 8), formula)
    assert ours.pmax == pytest.approx(storm, rel=2e-6, abs=1e-9)


def drift_chain(length: int, forward: float, back: float) -> ExplicitMDP:
    """States 0..length; ``go`` moves up w.p. ``forward``, down w.p. ``back``, else stays;
    state 0 reflects (down stays), ``length`` is the absorbing goal. With forward
    1/16 and back 7/8 the goal is reached with probability 1, after about 14^length steps.
    """
    rows = []
    for s in range(length):
        rows += [(s, 0, s + 1, forward), (s, 0, max(s - 1, 0), back)]
        rows.append((s, 0, s, 1 - forward - back))
    rows.append((length, 0, length, 1.0))
    labels = [[] for _ in range(length)] + [["goal"]]
    return ExplicitMDP.from_transitions(["go"], rows, labels, 0)


def test_drifting_chain_is_decided_by_graph_analysis():
    model = drift_chain(15, 1 / 16, 7 / 8)
    p = build_product(model, Task("F goal"))
    sat = policy_satisfaction(p, np.zeros(p.n_states, dtype=int))
    # Probability 1 by graph analysis; a linear solve of (I - P) x = b gives garbage here.
    assert sat.probability == 1.0 and sat.precision == 0.0 and sat.method == "graph"
    assert pmax(model, "F goal").pmax == 1.0


def leaky_ladder(n: int, leak: float):
    """A chain climbing n levels against a 14:1 drift: from level s up w.p. 1/16, down
    w.p. 7/8; from level 0 it leaks into a hole w.p. ``leak`` instead of moving down.
    Returns ``(P, target, exact values)`` (gambler's ruin: the differences
    ``h(s+1) - h(s)`` grow by the drift ratio; ``up (h(1) - h(0)) = leak h(0)``).
    """
    import scipy.sparse as sp

    up, down = 1 / 16, 7 / 8
    rows, cols, vals = [], [], []
    for s in range(n):
        moves = [(s + 1, up), (s - 1, down)] if s else [(1, up), (n + 1, leak)]
        moves.append((s, 1 - up - (down if s else leak)))
        for t, q in moves:
            rows.append(s), cols.append(t), vals.append(q)
    rows += [n, n + 1]
    cols += [n, n + 1]
    vals += [1.0, 1.0]
    P = sp.csr_matrix((vals, (rows, cols)), shape=(n + 2, n + 2))
    target = np.zeros(n + 2, dtype=bool)
    target[n] = True
    steps = (leak / up) * (down / up) ** np.arange(n)
    h0 = 1.0 / (1.0 + steps.sum())
    exact = np.r_[h0 * (1.0 + np.r_[0.0, np.cumsum(steps)[:-1]]), 1.0, 0.0]
    return P, target, exact


def test_chain_values_within_their_precision():
    P, target, exact = leaky_ladder(12, 1 / 16)
    bounds = chain_reach(P, target)
    assert bounds.precision <= 1e-9
    assert np.all(bounds.lower <= exact + 1e-15) and np.all(exact <= bounds.upper + 1e-15)


def test_ill_conditioned_chain_reports_what_it_can_guarantee():
    # A leak of 1e-12 makes absorption take ~10^12 steps: no method in floating point
    # pins the values to 1e-9 in a second; the bounds must still hold, and say so.
    from deepqsq.exact.evaluate import PrecisionWarning, _precision_message

    P, target, exact = leaky_ladder(12, 1e-12)
    bounds = chain_reach(P, target, max_seconds=1.0)
    assert np.all(bounds.lower <= exact + 1e-15) and np.all(exact <= bounds.upper + 1e-15)
    assert np.all(np.abs(bounds.value - exact) <= bounds.precision + 1e-15)
    assert "precision" in _precision_message("x", bounds.precision, 1e-9)
    assert issubclass(PrecisionWarning, UserWarning)


def test_horizon_metrics_round_before_violation_on_a_lake():
    model = lake(20, 2, 0.12)
    res = pmax(model, "GF g0 & GF g1 & G !hole")
    h = horizon_metrics(res.product, res.policy, 50)
    assert h.precision <= 1e-9
    assert 0.0 <= h.p_round_before_violation <= 1.0
