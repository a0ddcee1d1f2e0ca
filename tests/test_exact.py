"""Exact evaluation against hand-solved MDPs, the paper's statements and Storm."""

from __future__ import annotations

import tempfile
import warnings
from fractions import Fraction

import numpy as np
import pytest
import spot
from conftest import needs_stormpy, random_mdp

from deepqsq.exact import build_product, horizon_metrics, max_expected_rounds, pmax, policy_satisfaction
from deepqsq.exact.evaluate import PmaxZeroWarning
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product import Task
from envs.grid.env import GridWorldEnv
from envs.grid.paper import PHI1, PHI2, SLIPPERY_LAYOUT, safe_absorbing_grid, slippery_grid


def gamble():
    """s0 --safe--> s0 (0.5) / s1 goal (0.5); s0 --risky--> s1 (0.9) / s2 unsafe (0.1); s1, s2 absorbing."""
    rows = [(0, 0, 0, 0.5), (0, 0, 1, 0.5), (0, 1, 1, 0.9), (0, 1, 2, 0.1), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    return ExplicitMDP.from_transitions(["safe", "risky"], rows, [[], ["goal"], ["unsafe"]], 0)


def test_hand_solved_gamble():
    m = gamble()
    assert pmax(m, "F goal & G !unsafe").pmax == pytest.approx(1.0)
    assert pmax(m, "F unsafe").pmax == pytest.approx(0.1)
    assert pmax(m, "X goal").pmax == pytest.approx(0.9)
    assert pmax(m, "X X goal").pmax == pytest.approx(0.5 + 0.5 * 0.9)  # safe first, then risky if still in s0
    r = pmax(m, "GF goal")
    assert r.pmax == pytest.approx(1.0)
    sat = policy_satisfaction(r.product, r.policy)
    assert sat.probability == pytest.approx(1.0)


def test_hand_solved_g_not_goal_is_not_one():
    # Every action of s0 reaches goal eventually with probability 1 unless risky hits unsafe.
    m = gamble()
    assert pmax(m, "G !goal").pmax == pytest.approx(0.1)


def test_example1_per_cell_deterministic_and_stochastic():
    det = pmax(safe_absorbing_grid().unwrapped.model, PHI1)
    env = safe_absorbing_grid(stochastic=True).unwrapped
    sto = pmax(env.model, PHI1)
    unsafe = np.array(["c" in lab for lab in env.model.labels])
    assert np.allclose(det.per_state[~unsafe], 1.0) and np.allclose(det.per_state[unsafe], 0.0)
    # Stochastic: every safe cell reaches an absorbing cell surely, except (1,2) and (4,2),
    # whose every move slips onto a c cell with probability 0.2 (the paper says 1.0, 0.9 or 0.8).
    vals = {env.model.name(s): v for s, v in enumerate(sto.per_state)}
    assert vals["(1,2)"] == pytest.approx(0.8) and vals["(4,2)"] == pytest.approx(0.8)
    others = [v for k, v in vals.items() if k not in ("(1,2)", "(4,2)") and not unsafe[env.state_of_cell(*eval(k))]]
    assert np.allclose(others, 1.0)
    assert sto.pmax == pytest.approx((13 + 1.6) / 15)


def test_example2_pmax_is_zero_with_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = pmax(slippery_grid().unwrapped.model, PHI2)
    assert r.pmax == 0.0 and np.all(r.per_state == 0.0)
    assert any(issubclass(w.category, PmaxZeroWarning) for w in caught)
    # With sideways slips the same layout is solvable.
    side = GridWorldEnv(SLIPPERY_LAYOUT, "sideways", 0.85).model
    assert pmax(side, PHI2, warn=False).pmax > 0.9


def test_optimal_policy_attains_pmax():
    rng = np.random.default_rng(5)
    gen = spot.randltl(["a", "b"], seed=3, tree_size=(8, 20), simplify=3)
    for _ in range(40):
        f = str(next(gen))
        m = random_mdp(rng, int(rng.integers(3, 9)), ["a", "b"])
        r = pmax(m, f, warn=False)
        sat = policy_satisfaction(r.product, r.policy)
        assert sat.probability == pytest.approx(r.pmax, abs=1e-9), f
        assert np.allclose(sat.values, r.values, atol=1e-9)


def test_stochastic_policy_and_bad_policies():
    m = gamble()
    task = Task("F goal & G !unsafe")
    p = build_product(m, task)
    probs = np.zeros((p.n_states, p.n_actions))
    mask = p.action_mask()
    probs[mask] = 1.0
    probs /= np.maximum(probs.sum(1, keepdims=True), 1)
    x0 = p.start[0]
    probs[x0] = [0.5, 0.5]
    sat = policy_satisfaction(p, probs)
    # From s0: each step reaches goal w.p. 0.25 + 0.45, unsafe w.p. 0.05, else stays (0.25).
    assert sat.probability == pytest.approx(0.7 / 0.75)
    with pytest.raises(ValueError, match="unavailable"):
        bad = np.zeros(p.n_states, dtype=int) + 1
        policy_satisfaction(p, bad)
    with pytest.raises(ValueError, match="sum to"):
        policy_satisfaction(p, probs * 0.5)


def test_horizon_metrics_by_hand():
    # A 3-cell corridor: S . unsafe; "right" moves right w.p. 0.5 (else stays).
    rows = [(0, 0, 1, 0.5), (0, 0, 0, 0.5), (1, 0, 2, 0.5), (1, 0, 1, 0.5), (2, 0, 2, 1.0)]
    m = ExplicitMDP.from_transitions(["right"], rows, [["goal"], [], ["unsafe"]], 0)
    p = build_product(m, Task("GF goal & G !unsafe"))
    pol = np.zeros(p.n_states, dtype=int)
    h = horizon_metrics(p, pol, 3)
    # Violation within 3 steps needs two moves among three: P = 3 * 0.5^3 + 0.5^3... = 0.5
    assert h.p_safe == pytest.approx(0.5)
    # A round completes on each step that (re-)enters the goal cell: stays at t=1,2,3.
    assert h.expected_rounds == pytest.approx(0.5 + 0.25 + 0.125)
    assert h.p_round_before_violation == pytest.approx(0.5)
    with pytest.raises(ValueError):
        horizon_metrics(p, pol, 0)


def test_max_expected_rounds_by_hand():
    # A round completes on each step that (re-)enters the goal cell. "slow" returns to
    # the goal every 2 steps; "fast" stays every step but falls into unsafe w.p. 0.2.
    rows = [
        (0, 0, 1, 1.0),  # slow: goal -> corridor
        (1, 0, 0, 1.0),  # corridor -> goal
        (0, 1, 0, 0.8),  # fast: stay in goal w.p. 0.8
        (0, 1, 2, 0.2),  # ... or fall into unsafe
        (2, 0, 2, 1.0),
        (1, 1, 0, 1.0),
        (2, 1, 2, 1.0),
    ]
    m = ExplicitMDP.from_transitions(["slow", "fast"], rows, [["goal"], [], ["unsafe"]], 0)
    p = build_product(m, Task("GF goal & G !unsafe"))
    # H = 1: fast expects 0.8 round, slow 0. H = 2: slow-then-back = 1, fast twice = 0.8 + 0.64.
    assert max_expected_rounds(p, 1)[0] == pytest.approx(0.8)
    assert max_expected_rounds(p, 2)[0] == pytest.approx(0.8 + 0.64)
    # V_t = max(0.8 (1 + V_{t-1}), W_{t-1}) with W_t = 1 + V_{t-1} from the corridor.
    v, w = 0.0, 0.0
    for _ in range(30):
        v, w = max(0.8 * (1 + v), w), 1 + v
    assert max_expected_rounds(p, 30)[0] == pytest.approx(v)
    with pytest.raises(ValueError):
        max_expected_rounds(p, 0)


def test_max_expected_rounds_bounds_every_policy():
    rng = np.random.default_rng(0)
    m = slippery_grid().unwrapped.model
    task = Task(PHI2)
    p = build_product(m, task)
    best, per_state = max_expected_rounds(p, 60)
    mask = p.action_mask()
    for _ in range(5):
        pol = rng.random(mask.shape) * mask
        pol[~mask.any(1), 0] = 1.0
        pol = pol / pol.sum(1, keepdims=True)
        pol[p.collapsed] = 0
        assert horizon_metrics(p, pol, 60).expected_rounds <= best + 1e-9
    r = pmax(m, PHI2, product=p, warn=False)
    assert horizon_metrics(p, r.policy, 60).expected_rounds <= best + 1e-9
    assert np.nanmax(per_state) >= best


def test_slippery_horizon_metrics_are_proper_probabilities():
    m = slippery_grid().unwrapped.model
    r = pmax(m, PHI2, warn=False)
    h = horizon_metrics(r.product, r.policy, 200)
    assert 0.0 <= h.p_safe <= 1.0 and h.expected_rounds >= 0.0
    assert 0.0 <= h.p_round_before_violation <= 1.0


@pytest.mark.parametrize("formula, expected", [("b U X b", 0.7), ("a U X X b", 1 / 2 + 1 / 4 + 1 / 12)])
def test_notes_formulas_lose_nothing(formula, expected):
    """docs/paper.md, automata: a semi-deterministic automaton loses probability on these."""
    # One state chain with labels drawn i.i.d.: a w.p. 1/2, b w.p. p_b, so values are closed-form.
    if formula == "b U X b":
        # s0 (start, unlabelled) then i.i.d. b w.p. 0.7: b U X b holds iff the 2nd letter is b
        # or ... (first letter has no b): P = 0.7.
        rows = [(0, 0, 1, 0.7), (0, 0, 2, 0.3), (1, 0, 1, 0.7), (1, 0, 2, 0.3), (2, 0, 1, 0.7), (2, 0, 2, 0.3)]
        m = ExplicitMDP.from_transitions(["go"], rows, [[], ["b"], []], 0)
    else:
        # Start labelled a, then letters with a, b independent w.p. 1/2: XXb at k = 0 (1/2),
        # at k = 1 (1/4), at k >= 2 it needs a in w_1 and a, !b in w_2..w_{k-1}: 1/12 in all.
        rows = []
        for s in range(5):
            for d in range(1, 5):
                rows.append((s, 0, d, 0.25))
        m = ExplicitMDP.from_transitions(["go"], rows, [["a"], [], ["a"], ["b"], ["a", "b"]], 0)
    assert pmax(m, formula, warn=False).pmax == pytest.approx(expected)


def storm_pmax(model, formula, aps):
    import stormpy

    from deepqsq.models.prism import storm_formula, to_prism

    with tempfile.NamedTemporaryFile("w", suffix=".prism", delete=False) as fh:
        fh.write(to_prism(model, aps))
    program = stormpy.parse_prism_program(fh.name)
    props = stormpy.parse_properties(f"Pmax=? [ {storm_formula(formula)} ]", program)
    built = stormpy.build_model(program, props)
    return stormpy.model_checking(built, props[0]).get_value(built.initial_states[0])


@needs_stormpy
def test_agrees_with_storm_on_random_models():
    rng = np.random.default_rng(2024)
    aps = ["a", "b", "c"]
    gen = spot.randltl(aps, seed=99, tree_size=(8, 18), simplify=3)
    for _ in range(120):
        f = str(next(gen))
        m = random_mdp(rng, int(rng.integers(3, 8)), aps)
        ours = pmax(m, f, warn=False).pmax
        assert ours == pytest.approx(storm_pmax(m, f, aps), abs=1e-6), f


@needs_stormpy
def test_agrees_with_storm_on_paper_grids():
    for env, f in (
        (safe_absorbing_grid(stochastic=True).unwrapped, PHI1),
        (GridWorldEnv(SLIPPERY_LAYOUT, "sideways", 0.85), PHI2),
    ):
        m = env.model
        for s in (0, 5, 11):
            one = ExplicitMDP.from_arrays(m.actions, m.src, m.act, m.dst, m.prob, m.labels, s, m.n_states)
            assert pmax(one, f, warn=False).pmax == pytest.approx(storm_pmax(one, f, sorted(m.propositions)), abs=1e-6)


def test_violation_after_the_task_is_lost_still_counts():
    """X a fails on the second letter; the run then stands on c: not safe (reviewer's case)."""
    m = ExplicitMDP.from_transitions(["go"], [(0, 0, 1, 1.0), (1, 0, 2, 1.0), (2, 0, 2, 1.0)], [[], [], ["c"]], 0)
    p = build_product(m, Task("X a & G !c"))
    assert horizon_metrics(p, np.zeros(p.n_states, dtype=int), 5).p_safe == 0.0
    assert horizon_metrics(p, np.zeros(p.n_states, dtype=int), 1).p_safe == 1.0


def test_per_state_values_of_unbuilt_starts_are_nan():
    m = ExplicitMDP.from_transitions(["x"], [(0, 0, 0, 1.0), (1, 0, 1, 1.0)], [["a"], ["c"]], 0)
    p = build_product(m, Task("GF a & G !c"), from_states="initial")
    pol = np.zeros(p.n_states, dtype=int)
    h = horizon_metrics(p, pol, 5)
    assert h.p_safe == 1.0 and h.p_safe_per_state[0] == 1.0 and np.isnan(h.p_safe_per_state[1])
    sat = policy_satisfaction(p, pol)
    assert sat.probability == 1.0 and np.isnan(sat.per_state[1])


def _stiff_mdp(rng: np.random.Generator, n: int):
    """States 0..n-1 undecided, n goal, n+1 sink; every choice stays put with
    probability 1 - leak, leak drawn from 1e-10 .. 0.3 (stiff self-loops make
    ``B(u)(x) - u(x)`` a leak-sized multiple of the error of a candidate ``u``)."""
    rows = []
    for s in range(n):
        for a in range(3):
            leak = float(rng.choice([1e-10, 1e-7, 1e-3, 0.3]))
            weights = rng.random(n + 2) * (rng.random(n + 2) < 0.6)
            weights[s] = 0.0
            if weights.sum() == 0:
                weights[n + 1] = 1.0
            rows.append((s, a, s, 1.0 - leak))
            for d in np.flatnonzero(weights):
                rows.append((s, a, int(d), leak * weights[d] / weights.sum()))
    for s in (n, n + 1):
        for a in range(3):
            rows.append((s, a, s, 1.0))
    labels = [[] for _ in range(n)] + [["goal"], []]
    return ExplicitMDP.from_transitions(["a", "b", "c"], rows, labels, 0), rows


def _exact_pmax(rows, n: int) -> Fraction:
    """Pmax(F goal) from state 0, in rationals: every memoryless deterministic policy
    solved exactly (they suffice for reachability), rows normalised by their sums."""
    import itertools

    P = {}
    for s, a, d, p in rows:
        if s < n:
            P.setdefault((s, a), {}).setdefault(d, Fraction(0))
            P[(s, a)][d] += Fraction(p)
    best = Fraction(0)
    for policy in itertools.product(range(3), repeat=n):
        # x = b + Q x on the undecided states, Gauss-Jordan in rationals.
        A = [[Fraction(0)] * (n + 1) for _ in range(n)]
        for s in range(n):
            row = P[(s, policy[s])]
            total = sum(row.values())
            A[s][s] += 1
            for d, p in row.items():
                if d < n:
                    A[s][d] -= p / total
                elif d == n:
                    A[s][n] += p / total
        # States that cannot reach the goal under this policy make A singular; drop them.
        reach = {s for s in range(n) if A[s][n] > 0}
        changed = True
        while changed:
            changed = False
            for s in range(n):
                if s not in reach and any(d in reach and p > 0 for d, p in P[(s, policy[s])].items()):
                    reach.add(s)
                    changed = True
        if 0 not in reach:
            continue
        idx = sorted(reach)
        M = [[A[i][j] for j in idx] + [A[i][n]] for i in idx]
        k = len(idx)
        for c in range(k):
            piv = next(r for r in range(c, k) if M[r][c] != 0)
            M[c], M[piv] = M[piv], M[c]
            for r in range(k):
                if r != c and M[r][c] != 0:
                    f = M[r][c] / M[c][c]
                    M[r] = [x - f * y for x, y in zip(M[r], M[c], strict=True)]
        value = M[idx.index(0)][k] / M[idx.index(0)][idx.index(0)]
        best = max(best, value)
    return best


@pytest.mark.parametrize("seed", range(12))
def test_stiff_self_loops_against_rational_arithmetic(seed):
    # A bound check with an absolute rounding slack accepted upper bounds 1e-5 below
    # Pmax on models like these (review of the first sound solver).
    rng = np.random.default_rng(seed)
    n = 4
    model, rows = _stiff_mdp(rng, n)
    res = pmax(model, "F goal")
    truth = float(_exact_pmax(rows, n))
    assert abs(res.pmax - truth) <= res.precision + 1e-15
    assert res.precision <= 1e-9
    sat = policy_satisfaction(res.product, res.policy)
    assert truth - 2 * res.precision - sat.precision - 1e-15 <= sat.probability <= truth + sat.precision + 1e-15
