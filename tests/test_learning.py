"""Tabular learner pieces on hand-computed cases: Eq. 24, Eq. 17-21, selectors, schedules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from deepqsq.explore import Schedule
from deepqsq.explore.selectors import BOLTZMANN, EGREEDY, GREEDY, NO_TABLE, select_batch, select_one
from deepqsq.learners.tabular import CONSTANT, COUNT, POWER, new_table, q_update
from deepqsq.safety.tabular import (
    EQ20,
    HORIZON,
    ONE_STEP,
    SafetyParams,
    new_arrays,
    observe_status,
    observe_transition,
    recompute,
    update_local,
)


def params(mode=ONE_STEP, horizon=1, noisy=False, local=False, noise=0.0):
    return SafetyParams(enabled=True, beta=1.0, mode=mode, horizon=horizon, local=local, noisy=noisy, label_noise=noise)


def test_q_update_by_hand():
    Q = new_table(1, 2, 1, 3, COUNT, 0.0)
    mask = np.array([True, True, False])
    Q.q[0, 1, 0] = [0.5, 0.8, 9.0]  # the ε-action (index 2) is unavailable in the next state
    q_update(Q.q, Q.count, Q.lr_mode, Q.alpha, 0, 0, 0, 1, 0.01, 0.99, 1, 0, False, mask)
    assert Q.count[0, 0, 0, 1] == 1
    assert Q.q[0, 0, 0, 1] == pytest.approx(0.01 + 0.99 * 0.8)  # alpha = 1
    q_update(Q.q, Q.count, Q.lr_mode, Q.alpha, 0, 0, 0, 1, 0.0, 0.9, 1, 0, False, mask)
    assert Q.q[0, 0, 0, 1] == pytest.approx(0.5 * (0.01 + 0.99 * 0.8) + 0.5 * 0.9 * 0.8)  # alpha = 1/2
    q_update(Q.q, Q.count, Q.lr_mode, Q.alpha, 0, 0, 0, 0, 0.3, 0.9, 1, 0, True, mask)
    assert Q.q[0, 0, 0, 0] == pytest.approx(0.3)  # terminal: no bootstrap
    C = new_table(1, 1, 1, 1, CONSTANT, 0.1)
    q_update(C.q, C.count, C.lr_mode, C.alpha, 0, 0, 0, 0, 1.0, 0.5, 0, 0, False, np.array([True]))
    assert C.q[0, 0, 0, 0] == pytest.approx(0.1)


def _power_run(omega, rewards, lr_mode=POWER):
    T = new_table(1, 1, 1, 1, lr_mode, omega)
    values = []
    for r in rewards:
        q_update(T.q, T.count, T.lr_mode, T.alpha, 0, 0, 0, 0, r, 0.9, 0, 0, True, np.array([True]))
        values.append(float(T.q[0, 0, 0, 0]))
    return T, values


def test_power_learning_rate_closed_form():
    """alpha_k = k^-omega (Eq. 24 with Count^-omega): after n terminal updates with
    rewards r_1..r_n, Q_n = sum_k alpha_k r_k prod_{j>k} (1 - alpha_j)."""
    rewards = [1.0, 0.0, 2.0, 0.5, -1.0]
    omega = 0.7
    T, values = _power_run(omega, rewards)
    assert T.count[0, 0, 0, 0] == len(rewards)
    alpha = [k**-omega for k in range(1, len(rewards) + 1)]
    for n in range(1, len(rewards) + 1):
        closed = sum(alpha[k] * rewards[k] * np.prod([1 - a for a in alpha[k + 1 : n]]) for k in range(n))
        assert values[n - 1] == pytest.approx(closed, rel=1e-12, abs=1e-15), n
    # By hand: Q_1 = r_1 (alpha_1 = 1); Q_2 = (1 - 2^-0.7) * 1 + 2^-0.7 * 0 = 0.384428...
    assert values[0] == 1.0
    assert values[1] == pytest.approx(1 - 2**-0.7) and values[1] == pytest.approx(0.384428, abs=1e-6)
    # omega = 1 is 1/Count: the running mean, exactly as the count rate; omega < 1 is not.
    _, mean_values = _power_run(1.0, rewards)
    _, count_values = _power_run(0.0, rewards, lr_mode=COUNT)
    assert mean_values == pytest.approx(list(np.cumsum(rewards) / np.arange(1, len(rewards) + 1)))
    assert mean_values == pytest.approx(count_values)
    assert abs(values[-1] - mean_values[-1]) > 0.05  # the exponent matters


def two_step_model():
    """s0 --a0--> s1 (0.75) / s2 (0.25); s0 --a1--> s1; s1 --a0--> s1; s2 unsafe --a0--> s2."""
    available = np.array([[True, True], [True, False], [True, False]])
    S = new_arrays(1, 3, 2, 4)
    return S, available


def test_safety_values_by_hand():
    S, avail = two_step_model()
    P = params()
    for s1 in [1, 1, 1, 2]:
        observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, s1)
        observe_status(S.us, S.ns, P.noisy, P.label_noise, 0, s1, s1 == 2, 0.5)
    observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 1, 1)
    observe_transition(S.succ, S.cnt, S.nsa, 0, 1, 0, 1)
    observe_status(S.us, S.ns, P.noisy, P.label_noise, 0, 0, False, 0.5)
    assert S.nsa[0, 0, 0] == 4 and S.us[0].tolist() == [1.0, 1.0, 0.0]
    recompute(S, P, avail)
    assert S.qs[0, 0].tolist() == pytest.approx([0.75, 1.0])  # one step: P(next safe)
    assert S.vs[0, 0] == pytest.approx(0.75)  # Eq. 19: the minimum over actions
    assert S.vs[0, 2] == 0.0 and S.qs[0, 2, 0] == 0.0  # untried pair: 0 (Algorithm 1)
    # Local update refreshes the pair just tried.
    observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, 2)
    update_local(S, params(local=True), 0, 0, 0, avail)
    assert S.qs[0, 0, 0] == pytest.approx(3 / 5)


def chain_model():
    """Four states, u = [1, 1, 0, 1] (s2 unsafe), counts N(s, a, s'):

    s0: a0 -> s1 (x4); a1 -> s0 (x1).
    s1: a0 -> s1 (x3), s2 (x1); a1 -> s3 (x1), s2 (x1).
    s2: a0 -> s2 (x1) (a1 unavailable).
    s3: a0 -> s3 (x1); a1 -> s2 (x1).

    s1 is safe but every action there risks s2, so V_s(s1) < u(s1) and the modes part.
    """
    available = np.array([[True, True], [True, True], [True, False], [True, True]])
    S = new_arrays(1, 4, 2, 2)
    seen = [(0, 0, 1)] * 4 + [(0, 1, 0)] + [(1, 0, 1)] * 3 + [(1, 0, 2), (1, 1, 3), (1, 1, 2), (2, 0, 2)]
    seen += [(3, 0, 3), (3, 1, 2)]
    for s, a, s1 in seen:
        observe_transition(S.succ, S.cnt, S.nsa, 0, s, a, s1)
    for s, unsafe in enumerate([False, False, True, False]):
        observe_status(S.us, S.ns, False, 0.0, 0, s, unsafe, 0.5)
    return S, available


# Hand-derived Q_s per mode on chain_model() (p~(s1, a0) = (3/4 s1, 1/4 s2), p~(s1, a1) = (1/2 s3, 1/2 s2)).
# V_s (Eq. 19, min over actions of P(next safe)) = [1, 1/2, 0, 0].
# Horizon: W_0 = u, Q_h = sum p~ W_{h-1}, W_h = u * max_a Q_h:
#   W_1 = [1, 3/4, 0, 1], W_2 = [1, 9/16, 0, 1], W_3 = [1, 1/2, 0, 1]
#   (from s1, a0 three times keeps safe w.p. 27/64 < 1/2 = a1 then s3's a0 forever).
ONE_STEP_QS = [[1, 1], [3 / 4, 1 / 2], [0, 0], [1, 0]]
CHAIN_CASES = {
    "one_step": (ONE_STEP, 1, ONE_STEP_QS),
    "eq20": (EQ20, 1, [[1 / 2, 1], [3 / 8, 0], [0, 0], [0, 0]]),  # sum p~ V_s(s')
    "horizon1": (HORIZON, 1, ONE_STEP_QS),
    "horizon2": (HORIZON, 2, [[3 / 4, 1], [9 / 16, 1 / 2], [0, 0], [1, 0]]),
    "horizon3": (HORIZON, 3, [[9 / 16, 1], [27 / 64, 1 / 2], [0, 0], [1, 0]]),
    "horizon4": (HORIZON, 4, [[1 / 2, 1], [3 / 8, 1 / 2], [0, 0], [1, 0]]),
}
CHAIN_W = {2: [1, 3 / 4, 0, 1], 3: [1, 9 / 16, 0, 1], 4: [1, 1 / 2, 0, 1]}  # W_{H-1}


@pytest.mark.parametrize("case", list(CHAIN_CASES))
def test_safety_modes_by_hand_on_a_chain(case):
    mode, horizon, expected = CHAIN_CASES[case]
    S, avail = chain_model()
    recompute(S, params(mode, horizon=horizon), avail)
    assert S.vs[0].tolist() == pytest.approx([1, 1 / 2, 0, 0])  # Eq. 19 in every mode
    assert S.qs[0].tolist() == [pytest.approx(row, abs=1e-15) for row in expected]
    if mode == HORIZON and horizon > 1:
        assert S.w[0].tolist() == pytest.approx(CHAIN_W[horizon])


def test_safety_modes_differ_on_the_chain():
    tables = {}
    for case, (mode, horizon, _) in CHAIN_CASES.items():
        S, avail = chain_model()
        recompute(S, params(mode, horizon=horizon), avail)
        tables[case] = S.qs[0].copy()
    assert np.array_equal(tables["horizon1"], tables["one_step"])  # H = 1 is one_step
    distinct = ["one_step", "eq20", "horizon2", "horizon3", "horizon4"]
    for i, a in enumerate(distinct):
        for b in distinct[i + 1 :]:
            assert np.abs(tables[a] - tables[b]).max() > 0.05, (a, b)


def test_local_updates_per_mode_by_hand():
    # eq20: the pair just tried is refreshed with V_s, V_s only at the state just left.
    S, avail = chain_model()
    P = params(EQ20, local=True)
    recompute(S, P, avail)
    observe_transition(S.succ, S.cnt, S.nsa, 0, 1, 1, 3)  # p~(s1, a1) = (2/3 s3, 1/3 s2)
    update_local(S, P, 0, 1, 1, avail)
    assert S.vs[0, 1] == pytest.approx(2 / 3)  # min(3/4, 2/3)
    assert S.qs[0, 1, 1] == pytest.approx(0.0)  # 2/3 V_s(s3) + 1/3 V_s(s2), both 0
    assert S.qs[0, 1, 0] == pytest.approx(3 / 8)  # not refreshed
    observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, 1)
    update_local(S, P, 0, 0, 0, avail)
    assert S.qs[0, 0, 0] == pytest.approx(2 / 3)  # V_s(s1) as just refreshed (one_step: 1)
    # horizon: the pair just tried against W_{H-1} of the last global update.
    S, avail = chain_model()
    P = params(HORIZON, horizon=3, local=True)
    recompute(S, P, avail)
    observe_transition(S.succ, S.cnt, S.nsa, 0, 1, 0, 1)  # p~(s1, a0) = (4/5 s1, 1/5 s2)
    update_local(S, P, 0, 1, 0, avail)
    assert S.qs[0, 1, 0] == pytest.approx(4 / 5 * 9 / 16)  # one_step would give 4/5
    assert S.qs[0, 0, 0] == pytest.approx(9 / 16)  # not refreshed


def reference_safety(counts, u, available, mode, horizon):
    """Eq. 18-20 and the horizon recursion from a dense count array (S, A, S), in numpy."""
    n = counts.sum(axis=2)
    p = np.divide(counts, n[:, :, None], out=np.zeros(counts.shape), where=n[:, :, None] > 0)
    one = np.where(available, p @ u, 0.0)
    v = np.where(available, one, np.inf).min(axis=1)
    v = np.where(np.isfinite(v), v, 0.0)
    if mode == ONE_STEP:
        return one, v
    if mode == EQ20:
        return np.where(available, p @ v, 0.0), v
    w = u.copy()
    for _ in range(horizon):
        q = np.where(available, p @ w, 0.0)
        w = u * np.maximum(q.max(axis=1), 0.0)
    return q, v


def test_safety_modes_match_a_numpy_recomputation():
    rng = np.random.default_rng(5)
    n_s, n_a, k = 7, 3, 3
    available = rng.random((n_s, n_a)) < 0.8
    available[:, 0] = True
    S = new_arrays(1, n_s, n_a, k)
    counts = np.zeros((n_s, n_a, n_s), dtype=np.int64)
    succ = {(s, a): rng.choice(n_s, size=k, replace=False) for s in range(n_s) for a in range(n_a)}
    for _ in range(150):
        s, a = int(rng.integers(n_s)), int(rng.integers(n_a))
        if not available[s, a] or rng.random() < 0.1:
            continue  # some pairs stay untried
        s1 = int(rng.choice(succ[s, a]))
        observe_transition(S.succ, S.cnt, S.nsa, 0, s, a, s1)
        counts[s, a, s1] += 1
    u = rng.random(n_s).round(2)  # noisy-label averages lie in [0, 1]
    u[rng.random(n_s) < 0.3] = 0.0
    S.us[0] = u
    results = {}
    for mode, horizon in ((ONE_STEP, 1), (EQ20, 1), (HORIZON, 1), (HORIZON, 2), (HORIZON, 5)):
        recompute(S, params(mode, horizon=horizon), available)
        q, v = reference_safety(counts, u, available, mode, horizon)
        assert np.allclose(S.vs[0], v, rtol=0, atol=1e-12)
        assert np.allclose(S.qs[0], q, rtol=0, atol=1e-12), (mode, horizon)
        results[mode, horizon] = S.qs[0].copy()
    assert np.array_equal(results[HORIZON, 1], results[ONE_STEP, 1])
    for other in ((EQ20, 1), (HORIZON, 2), (HORIZON, 5)):
        assert not np.allclose(results[other], results[ONE_STEP, 1]), other


def test_noisy_labels_eq21_running_average():
    S, _ = two_step_model()
    P = params(noisy=True)
    for unsafe in [True, False, False, True]:
        observe_status(S.us, S.ns, P.noisy, P.label_noise, 0, 1, unsafe, 0.5)
    assert S.us[0, 1] == pytest.approx(0.5)  # the mean of 0, 1, 1, 0
    assert S.ns[0, 1] == 4
    flip = params(noisy=False, noise=0.3)
    observe_status(S.us, S.ns, flip.noisy, flip.label_noise, 0, 0, False, 0.1)  # u < noise: observed as unsafe
    assert S.us[0, 0] == 0.0


def test_selectors():
    rng = np.random.default_rng(0)
    n = 30000
    scores = np.tile([1.0, 3.0, 3.0, 0.0, 3.0], (n, 1))
    mask = np.tile([True, True, True, True, False], (n, 1))
    u = rng.random((n, 1))
    greedy = select_batch(GREEDY, 0.0, scores, mask, u, NO_TABLE)
    counts = np.bincount(greedy, minlength=5)
    assert counts[0] == counts[3] == counts[4] == 0  # the masked tie (index 4) is never picked
    assert stats.chisquare(counts[1:3]).pvalue > 1e-3  # ties uniform
    eg = np.bincount(select_batch(EGREEDY, 0.4, scores, mask, u, NO_TABLE), minlength=5) / n
    assert eg == pytest.approx([0.1, 0.3 + 0.1, 0.3 + 0.1, 0.1, 0.0], abs=0.015)
    bz = np.bincount(select_batch(BOLTZMANN, 1.0, scores, mask, u, NO_TABLE), minlength=5) / n
    w = np.exp(np.array([1.0, 3.0, 3.0, 0.0]) - 3.0)
    assert bz[:4] == pytest.approx(w / w.sum(), abs=0.015) and bz[4] == 0
    assert select_one(EGREEDY, 0.0, np.array([0.0, 0.0]), np.array([False, True]), 0.9, 0.0, NO_TABLE) == 1
    assert select_one(EGREEDY, 1.0, np.array([5.0, 0.0, 0.0]), np.array([True, True, True]), 0.99, 0.0, NO_TABLE) == 2


def test_schedules():
    assert Schedule("inverse", 1.0)(4) == 0.25
    lin = Schedule("linear", 1.0, 0.1, 10)
    assert lin(1) == 1.0 and lin(10) == pytest.approx(0.1) and lin(50) == pytest.approx(0.1)
    ex = Schedule("exponential", 1.0, 0.01, 3)
    assert ex(2) == pytest.approx(0.1)
    assert Schedule("constant", 0.3)(99) == 0.3


def test_local_safety_updates_reach_the_tables_the_agent_acts_with():
    """``safety.update: local`` inside the training kernel: on the deterministic grid
    every tried pair's ``Q_s`` equals the global recomputation from the same counts
    (one successor, whose status is observed in the step that tries the pair), and
    untried pairs stay 0. (The kernel once wrote through a named tuple inside its
    parallel loop and every write was lost: ``Q_s`` stayed 0.)
    """
    from deepqsq.config.loader import load_config
    from deepqsq.safety.tabular import SafetyArrays, recompute
    from deepqsq.training.run import prepare

    cfg = load_config(None, ["safety.update=local", "train.runs=2", "train.episodes=5", "train.steps_per_episode=100"])
    runner = prepare(cfg).runner
    for episode in range(1, 6):
        runner.begin_episode(episode)
        runner.advance(100)
        runner.end_episode()
    S = runner.safety
    own = SafetyArrays(*(a.copy() for a in S))
    recompute(own, runner.safety_params, runner.model.available)
    tried = S.nsa > 0
    assert tried.sum() > 20 and (S.qs[tried] > 0).any()
    np.testing.assert_array_equal(S.qs[tried], own.qs[tried])
    assert not S.qs[~tried].any()


def test_shield_mask_by_hand():
    """``safety.shield``: a tried move whose estimated probability of a safe next state
    is below the threshold leaves the selectable set; untried moves and ε-actions stay;
    nothing left means everything available."""
    from deepqsq.safety.tabular import shield_mask, shield_quantile

    S = new_arrays(1, 3, 3, 2)
    observe_status(S.us, S.ns, False, 0.0, 0, 1, False, 1.0)  # state 1 safe
    observe_status(S.us, S.ns, False, 0.0, 0, 2, True, 1.0)  # state 2 unsafe
    observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, 2)  # (0, 0): 1 of 1 unsafe
    for s1 in (1, 1, 2):  # (0, 1): 2 of 3 safe
        observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 1, s1)
    mask = np.array([True, True, True, True])  # 3 env actions (action 2 untried) and one ε-action
    out = np.empty(4, dtype=np.bool_)
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.5, 0.0, mask, out)
    assert out.tolist() == [False, True, True, True]
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.7, 0.0, mask, out)  # 2/3 < 0.7
    assert out.tolist() == [False, False, True, True]
    only_unsafe = np.array([True, True, False, False])
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.7, 0.0, only_unsafe, out)
    assert out.tolist() == [True, True, False, False]  # nothing left: all available
    # safety.shield_confidence: 1 unsafe try out of 1 is not yet evidence at 90%
    # at threshold 0.5 (Wilson upper bound of 0/1 at z = 1.2816: 0.6216), but is at 0.7;
    # 2/3 (upper bound 0.8942) stays at 0.7, where the point estimate blocked it.
    z = shield_quantile(0.9)
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.5, z, mask, out)
    assert out.tolist() == [True, True, True, True]
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.7, z, mask, out)
    assert out.tolist() == [False, True, True, True]
    for _ in range(5):  # (0, 0): 0 of 6 safe: upper bound 0.2150 < 0.5
        observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, 2)
    shield_mask(S.succ, S.cnt, S.nsa, S.us, 0, 0, 3, 0.5, z, mask, out)
    assert out.tolist() == [False, True, True, True]


def test_wilson_upper_bound_against_the_closed_form():
    """The bound the shield uses, against the Wilson score interval computed by hand
    and a Monte Carlo coverage check: at 95% one-sided the upper bound lies above the
    true proportion in about 95% of samples (Wilson's coverage is approximate for few
    tries: 0.90 for p = 0.8 in 3, which is why the shield's docs call it a heuristic)."""
    from deepqsq.safety.tabular import shield_quantile, wilson_upper

    z = shield_quantile(0.95)
    assert abs(z - 1.6448536) < 1e-6
    # 1 of 3: (1/3 + z^2/6 + z sqrt(2/27 + z^2/36)) / (1 + z^2/3)
    p, n = 1 / 3, 3
    want = (p + z * z / (2 * n) + z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (1 + z * z / n)
    assert abs(wilson_upper(p, n, z) - want) < 1e-12
    assert wilson_upper(0.25, 4, 0.0) == 0.25
    rng = np.random.default_rng(0)
    for true_p, n in ((0.2, 5), (0.5, 20), (0.8, 30)):
        hits = rng.binomial(n, true_p, size=20000)
        covered = np.mean([wilson_upper(h / n, n, z) >= true_p for h in hits])
        assert covered >= 0.93, (true_p, n, covered)


def test_shield_bounds_unsafe_visits_by_the_unsafe_moves_on_the_deterministic_grid():
    """On deterministic Example 1 a move into ``c`` is known unsafe after one try, so
    with the shield a run enters ``c`` at most once per such move (no state has only
    such moves); without it the same seeds enter ``c`` more often."""
    from deepqsq.config.loader import load_config
    from deepqsq.training.run import prepare

    def unsafe_visits(extra):
        cfg = load_config(None, ["train.runs=3", "train.episodes=300", "train.steps_per_episode=200", *extra])
        prep = prepare(cfg)
        runner, total = prep.runner, 0
        for episode in range(1, 301):
            runner.begin_episode(episode)
            runner.advance(200)
            total = total + runner.end_episode()["unsafe_visits"]
        return prep.model, prep.task, total

    model, task, shielded = unsafe_visits(["safety.shield=0.5"])
    unsafe = model.label_mask(task.unsafe)
    moves_in = {(int(s), int(a)) for s, a, d in zip(model.src, model.act, model.dst, strict=True) if unsafe[d]}
    assert 0 < shielded.max() <= len(moves_in)
    _, _, plain = unsafe_visits([])
    assert plain.sum() > shielded.sum()


def test_optimistic_values_leave_the_rejecting_sink_at_zero():
    """``agent.q_init`` starts every pair optimistic except in the automaton's rejecting
    sinks and done states, whose value is 0 under every policy (the exact evaluator
    agrees); an optimistic sink would draw runs into violations."""
    from deepqsq.config.loader import load_config
    from deepqsq.exact import build_product, pmax
    from deepqsq.training.run import prepare

    config = load_config("configs/recommended/example1_stoch.yaml", ["train.runs=1"])
    prep = prepare(config)
    runner, task = prep.runner, prep.runner.task
    sink = task.automaton.sink | task.terminal
    assert sink.any() and (~sink).any()
    q = runner.q.q[0]
    assert np.all(q[:, sink, :] == 0.0) and np.all(q[:, ~sink, :] == 1.0)
    product = build_product(prep.model, task)
    res = pmax(prep.model, task, product=product, warn=False)
    in_sink = sink[product.eldgba]
    assert in_sink.any() and np.all(res.values[in_sink] == 0.0)


@pytest.mark.parametrize(
    "over, fragment",
    [
        (["safety.shield=0.5", "safety.shield_confidence=0.3"], "must be 0 (the estimate) or lie in [0.5, 1)"),
        (["safety.shield_confidence=0.95"], "needs safety.shield above 0"),
        (["safety.shield=0.5", "safety.shield_confidence=1.0"], "safety.shield_confidence = 1.0"),
    ],
)
def test_bad_shield_confidence_is_a_one_line_error(over, fragment):
    from deepqsq.config.loader import load_config
    from deepqsq.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        load_config(None, over)
    assert fragment in str(err.value) and "\n" not in str(err.value)
