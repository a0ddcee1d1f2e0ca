"""Tabular learner pieces on hand-computed cases: Eq. 24, Eq. 17-21, selectors, schedules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from deepqsq.explore import Schedule
from deepqsq.explore.selectors import BOLTZMANN, EGREEDY, GREEDY, NO_TABLE, select_batch, select_one
from deepqsq.learners.tabular import CONSTANT, COUNT, POWER, greedy_policy, new_table, q_update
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
    P = new_table(1, 1, 1, 1, POWER, 0.5 + 1e-9)
    for _ in range(4):
        q_update(P.q, P.count, P.lr_mode, P.alpha, 0, 0, 0, 0, 1.0, 0.0, 0, 0, True, np.array([True]))
    assert P.count[0, 0, 0, 0] == 4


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
    recompute(S, params(EQ20), avail)
    # Eq. 20: sum p~ V_s(s'); V_s(s1) = 1, V_s(s2) = 0 (untried).
    assert S.qs[0, 0].tolist() == pytest.approx([0.75, 1.0])
    observe_transition(S.succ, S.cnt, S.nsa, 0, 2, 0, 2)
    recompute(S, params(HORIZON, horizon=2), avail)
    # W1(s1) = u(s1) * max Q1(s1) = 1, W1(s2) = 0 * ... = 0: Q2(s0, a0) = 0.75.
    assert S.qs[0, 0].tolist() == pytest.approx([0.75, 1.0])
    # Local update refreshes the pair just tried.
    observe_transition(S.succ, S.cnt, S.nsa, 0, 0, 0, 2)
    update_local(S, params(local=True), 0, 0, 0, avail)
    assert S.qs[0, 0, 0] == pytest.approx(3 / 5)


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


def test_greedy_policy_splits_ties():
    q = np.array([[0.5, 0.5, 0.1], [0.0, 0.2, 0.9]])
    mask = np.array([[True, True, True], [True, True, False]])
    assert greedy_policy(q, mask).tolist() == [[0.5, 0.5, 0.0], [0.0, 1.0, 0.0]]


def test_schedules():
    assert Schedule("inverse", 1.0)(4) == 0.25
    lin = Schedule("linear", 1.0, 0.1, 10)
    assert lin(1) == 1.0 and lin(10) == pytest.approx(0.1) and lin(50) == pytest.approx(0.1)
    ex = Schedule("exponential", 1.0, 0.01, 3)
    assert ex(2) == pytest.approx(0.1)
    assert Schedule("constant", 0.3)(99) == 0.3
