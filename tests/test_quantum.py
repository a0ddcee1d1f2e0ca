"""Quantum action selection: Grover facts, noise, exact tables against the real circuit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import needs_ibm
from scipy import stats

from deepqsq.explore import Schedule
from deepqsq.explore.selectors import QUANTUM, select_batch
from deepqsq.quantum import (
    CONVENTION,
    CircuitSampler,
    action_distribution,
    action_table,
    grover_iterations,
    n_qubits,
    outcome_table,
)
from deepqsq.quantum.selector import QuantumSelector

GOLDEN = Path(__file__).parent / "data" / "quantum_golden.json"


def test_register_size_and_iterations():
    assert [n_qubits(m) for m in (1, 2, 3, 4, 5, 8, 9)] == [0, 1, 2, 2, 3, 3, 4]
    assert [grover_iterations(n) for n in (1, 2, 3, 4, 5)] == [1, 1, 2, 3, 4]
    with pytest.raises(ValueError):
        n_qubits(0)


@pytest.mark.parametrize("n, expected", [(2, 1.0), (3, 0.9453125), (4, 0.9613), (5, 0.9992)])
def test_noise_free_probability_of_the_marked_state(n, expected):
    table = outcome_table(n, 0.0, 0.0)
    assert table[0, 0] == pytest.approx(expected, abs=1e-4)
    assert np.allclose(np.diag(table), table[0, 0])  # every marked state alike without noise


def test_readout_noise_alone_is_independent_bit_flips():
    n, p = 3, 0.1
    table = outcome_table(n, 0.0, p)
    noise_free = outcome_table(n, 0.0, 0.0)
    for marked in range(2**n):
        for outcome in range(2**n):
            expected = sum(
                noise_free[marked, x] * p ** bin(x ^ outcome).count("1") * (1 - p) ** (n - bin(x ^ outcome).count("1"))
                for x in range(2**n)
            )
            assert table[marked, outcome] == pytest.approx(expected)
    # For n = 2 the noise-free circuit is deterministic: exactly p^h (1 - p)^(n - h).
    t2 = outcome_table(2, 0.0, p)
    for outcome in range(4):
        h = bin(outcome).count("1")
        assert t2[0, outcome] == pytest.approx(p**h * (1 - p) ** (2 - h))


@pytest.mark.parametrize("n, p", [(2, 0.1), (2, 0.01), (3, 0.1), (3, 0.01)])
def test_exact_table_agrees_with_20000_seeded_shots(n, p):
    marked = 2**n - 2
    exact = outcome_table(n, p, p)[marked]
    counts = CircuitSampler(p, p).counts(2**n, marked, 20_000, seed=1234 + n)
    assert counts.sum() == 20_000
    result = stats.chisquare(counts, 20_000 * exact)
    assert result.pvalue > 1e-3, (counts, exact)


def test_single_shot_selections_follow_the_table():
    sampler = CircuitSampler(0.1, 0.1)
    rng = np.random.default_rng(7)
    picks = np.bincount([sampler.select(4, 1, rng) for _ in range(300)], minlength=4)
    exact = action_table(4, 0.1, 0.1)[1]
    assert stats.chisquare(picks, 300 * exact).pvalue > 1e-3


def test_five_actions_reject_outcomes_beyond_the_actions():
    table = outcome_table(3, 0.05, 0.05)
    dist = action_distribution(5, 3, 0.05, 0.05)
    assert dist.shape == (5,) and dist.sum() == pytest.approx(1.0)
    assert np.allclose(dist, table[3, :5] / table[3, :5].sum())
    emp = action_distribution(5, 3, 0.05, 0.05, method="circuit", shots=20_000, seed=3)
    assert np.abs(emp - dist).max() < 0.02


def test_marked_probability_rises_as_noise_falls():
    for m in (4, 6, 8):
        probs = [action_distribution(m, 0, p, p)[0] for p in (0.1, 0.05, 0.02, 0.01, 0.0)]
        assert all(a < b for a, b in zip(probs, probs[1:])), (m, probs)


def test_golden_tables_of_the_pinned_convention():
    data = json.loads(GOLDEN.read_text())
    assert data["convention"] == CONVENTION
    for key, table in data["tables"].items():
        n, p = key.split(":")
        assert np.allclose(outcome_table(int(n), float(p), float(p)), table, atol=1e-9), key


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(n_actions=0, marked=0, p_gate=0.1, p_meas=0.1), "n_actions"),
        (dict(n_actions=4, marked=4, p_gate=0.1, p_meas=0.1), "marked"),
        (dict(n_actions=4, marked=0, p_gate=1.5, p_meas=0.1), "p_gate"),
        (dict(n_actions=4, marked=0, p_gate=0.1, p_meas=-0.1), "p_meas"),
        (dict(n_actions=4, marked=0, p_gate=0.1, p_meas=0.1, method="magic"), "method"),
        (dict(n_actions=4, marked=0, p_gate=0.1, p_meas=0.1, method="circuit", backend="ibm_nowhere"), "backend"),
        (dict(n_actions=4, marked=0, p_gate=0.1, p_meas=0.1, method="circuit", shots=0), "shots"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        action_distribution(**kwargs)


def test_selector_tables_and_batched_sampling():
    sel = QuantumSelector(Schedule("linear", 0.1, 0.01, 11), resolution=0.005)
    assert sel.parameter(1) == 0.1 and sel.parameter(11) == 0.01 and sel.parameter(4) == pytest.approx(0.075)
    table = sel.table(0.05, 6)
    assert table.shape == (7, 6, 6)
    assert np.allclose(table[4, :4, 3], 1.0) and np.allclose(table[6, :6, 5], 1.0)
    n = 40_000
    rng = np.random.default_rng(0)
    scores = np.tile([0.0, 1.0, 0.0, 0.0, 0.5, 0.0], (n, 1))
    mask = np.tile([True, True, False, True, True, True], (n, 1))  # M = 5, best = action 1 (rank 1)
    picks = select_batch(QUANTUM, 0.05, scores, mask, rng.random((n, 2)), table)
    counts = np.bincount(picks, minlength=6)
    assert counts[2] == 0
    expected = action_table(5, 0.05, 0.05)[1]
    assert stats.chisquare(counts[[0, 1, 3, 4, 5]], n * expected).pvalue > 1e-3


QSQ_LAYOUT = ["S . c .", ". . . .", "c . . a*"]
"""Reach the absorbing ``a*`` before any ``c`` (uniform slips): ``F a & G !c`` is a
reach-avoid problem, evaluated below without automata."""


def _reach_avoid(model, policy=None, tol=1e-14):
    """P(reach an ``a`` state before a ``c`` state) per env state: under ``policy``
    (float ``(S, A)``) by a linear solve, or maximal over policies by value iteration."""
    n, n_a = model.n_states, model.n_actions
    P = np.zeros((n, n_a, n))
    np.add.at(P, (model.src, model.act, model.dst), model.prob)
    goal = np.array(["a" in lab for lab in model.labels])
    bad = np.array(["c" in lab for lab in model.labels])
    if policy is None:
        x = goal.astype(float)
        while True:
            q = np.where(model.available, P @ x, -np.inf)
            new = np.where(goal, 1.0, np.where(bad, 0.0, q.max(axis=1)))
            if np.abs(new - x).max() <= tol:
                return new
            x = new
    chain = np.einsum("sa,sat->st", policy, P)
    # States from which the goal is reachable under the policy (others: 0).
    can = goal.copy()
    while True:
        more = can | (~bad & ((chain > 0) & can[None, :]).any(axis=1))
        if (more == can).all():
            break
        can = more
    solve = can & ~goal
    x = goal.astype(float)
    A = np.eye(solve.sum()) - chain[np.ix_(solve, solve)]
    x[solve] = np.linalg.solve(A, chain[np.ix_(solve, goal)].sum(axis=1))
    return x


def _qsq_config(kind):
    from deepqsq.config import load_config

    return load_config(
        None,
        [
            "env.id=deepqsq/GridWorld-v0",
            f"env.kwargs.layout={QSQ_LAYOUT}",
            "env.kwargs.dynamics=uniform",
            "env.kwargs.p=0.3",
            "task.formula=F a & G !c",
            f"explore.kind={kind}",
            "explore.schedule=linear",
            "explore.start=0.1",
            "explore.end=0.01",
            "train.runs=4",
            "train.episodes=10",
            "train.steps_per_episode=50",
            "train.plots=false",
        ],
    )


def test_qsq_training_runs(tmp_path):
    """Quantum exploration trains, and the reported satisfaction of every run's greedy
    policy is the exact value of that policy, recomputed here without automata."""
    from deepqsq.training.run import prepare, train
    from deepqsq.training.trainer import METRIC_COLUMNS

    prep = prepare(_qsq_config("quantum"))
    summary = train(prep, tmp_path / "quantum", progress=False)
    model, task, runner = prep.model, prep.task, prep.runner
    # Before the goal and without c the automaton stays in one state, without ε-moves.
    auto = task.automaton
    e0 = int(auto.next[auto.initial, task.ldgba.letter(())])
    assert auto.n_eps == 0 and auto.next[e0, task.ldgba.letter(())] == e0
    (start,) = model.start_states
    pmax = _reach_avoid(model)[start]
    assert 0.5 < pmax < 1 and summary["pmax"] == pytest.approx(pmax, abs=1e-9)
    sats = summary["policy_satisfaction"]
    assert len(sats) == 4
    for r in range(4):
        q = np.where(model.available, runner.q.q[r, :, e0, : model.n_actions], -np.inf)
        ties = model.available & (q == q.max(axis=1, keepdims=True))  # exact ties, split as the agent does
        value = _reach_avoid(model, ties / ties.sum(axis=1, keepdims=True))[start]
        assert 0.0 <= value <= pmax + 1e-12
        assert sats[r] == pytest.approx(value, abs=1e-9), r
    assert len(set(np.round(sats, 9))) > 1  # the runs learned different policies: the check has teeth
    # The noise level followed the schedule (0.1 down to 0.01 in steps of 0.01, on the 0.005 grid) ...
    rows = np.loadtxt(tmp_path / "quantum" / "metrics.csv", delimiter=",", skiprows=1)
    explore = rows[:, METRIC_COLUMNS.index("explore")].reshape(10, 4)  # episode-major
    assert (explore == explore[:, :1]).all()
    assert explore[:, 0].tolist() == pytest.approx([0.1 - 0.01 * k for k in range(10)])
    # ... and it acted: ε-greedy with the same seeds and schedule learns other tables.
    other = prepare(_qsq_config("egreedy"))
    train(other, tmp_path / "egreedy", progress=False)
    assert not np.array_equal(other.runner.q.q, runner.q.q)


@needs_ibm
def test_fake_belem_backend_runs_the_circuit():
    dist = action_distribution(4, 0, 0.0, 0.0, method="circuit", shots=2048, backend="fake_belem", seed=5)
    assert dist.shape == (4,) and dist.sum() == pytest.approx(1.0)
    assert dist[0] == dist.max() and 0.3 < dist[0] < 0.95  # the device's own noise, not the ideal 1.0
