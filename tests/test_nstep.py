"""``dqn.n_step``: the n-step transitions equal the one-step transitions of the same
steps chained by hand (returns, discounts, states reached, terminal flags; real and
counterfactual chains), episode ends cut the chains, resume is exact, bad settings are
refused with one line."""

from __future__ import annotations

import numpy as np
import pytest

from deepqsq.config import load_config
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare

BASE = [
    "task.formula=(!c U a) & (!c U b)",  # the paper's grid; three live automaton states
    "task.on_accept=terminate",
    "task.on_violation=terminate",
    "task.r_F=0.5",
    "task.gamma_F=0.9",
    "agent.kind=dqn",
    "explore.schedule=constant",
    "explore.start=1.0",
    "safety.enabled=false",
    "train.runs=1",
    "train.plots=false",
    "train.autoreset=true",
    "train.max_episode_steps=100",
    "dqn.n_envs=4",
    "dqn.hidden=[16]",
    "dqn.learning_starts=1000000000",  # no updates: both runs take the same steps
    "dqn.buffer_size=100000",
]
STEPS = 500


def _buffer(n_step: int, counterfactual: bool):
    """The transitions of ``STEPS`` vector steps, in the order stored."""
    config = load_config(None, [*BASE, f"dqn.n_step={n_step}", f"agent.counterfactual={str(counterfactual).lower()}"])
    runner = prepare(config).runner
    runner.begin_episode(1)
    run = runner.state[0]
    ends, restart = set(), run.restart_rows

    def logged_restart(rows):  # the copies whose episode ended at this vector step
        ends.update((run.vector_steps - 1, int(c)) for c in rows)
        restart(rows)

    run.restart_rows = logged_restart
    runner.advance(STEPS)
    n = run.buffer.size
    data = {k: v[:n].numpy() for k, v in run.buffer.data.items()}
    runner.ends = ends
    return data, run.product, runner


def _automaton_state(product, obs: np.ndarray) -> np.ndarray:
    """The E-LDGBA state of each network input, by its automaton features."""
    rows = product.automaton_features
    match = (obs[:, None, product.env.feature_dim :] == rows[None]).all(axis=2)
    assert (match.sum(axis=1) == 1).all()
    return match.argmax(axis=1)


def _one_step_table(counterfactual: bool):
    """(step, copy, e) -> the one-step transition, from the n = 1 buffer's order."""
    data, product, runner = _buffer(1, counterfactual)
    e = _automaton_state(product, data["obs"])
    copies = product.n
    live = runner.live_e
    table, i = {}, 0
    for t in range(STEPS):
        real = {}
        for c in range(copies):  # the real transitions: every copy, in row order
            table[t, c, int(e[i])] = i
            real[c] = int(e[i])
            i += 1
        if counterfactual:  # then each copy's relabelled ones (no ε-moves here)
            for c in range(copies):
                for ec in live:
                    if ec != real[c]:
                        table[t, c, int(ec)] = i
                        assert e[i] == ec
                        i += 1
    assert i == len(e)
    return data, table, product, runner.ends


@pytest.mark.parametrize("counterfactual", [False, True])
def test_n_step_transitions_equal_the_chained_one_step_ones(counterfactual):
    n = 3
    one, table, product, ends = _one_step_table(counterfactual)
    many, _, runner = _buffer(n, counterfactual)
    copies, live = product.n, runner.live_e
    e_one = _automaton_state(product, one["next_obs"])
    e_many = _automaton_state(product, many["obs"])
    # the chains emitted at step t + n - 1 start at step t: per copy the real one, then
    # (counterfactual) the copy's other live states
    i, checked, cut = 0, 0, 0
    for t in range(STEPS - n + 1):
        starts = [(c, int(e_many[i + c])) for c in range(copies)]
        if counterfactual:
            starts += [(c, int(ec)) for c in range(copies) for ec in live if ec != starts[c][1]]
        for c, e0 in starts:
            ret, disc, e, k = 0.0, 1.0, e0, 0
            while True:
                j = table[t + k, c, e]
                ret += disc * one["reward"][j]
                disc *= one["discount"][j]
                e = int(e_one[j])
                k += 1
                if one["terminal"][j] or k == n:
                    break
                if (t + k - 1, c) in ends:  # the copy's episode ended (reset, or the 100-step limit)
                    cut += 1
                    break
                assert np.array_equal(one["obs"][table[t + k, c, e]], one["next_obs"][j])
            assert many["obs"][i] == pytest.approx(one["obs"][table[t, c, e0]])
            assert many["action"][i] == one["action"][table[t, c, e0]]
            assert many["reward"][i] == pytest.approx(ret, abs=1e-6)
            assert many["discount"][i] == pytest.approx(disc, rel=1e-6)
            assert many["next_obs"][i] == pytest.approx(one["next_obs"][j])
            assert many["terminal"][i] == one["terminal"][j]
            assert (many["next_mask"][i] == one["next_mask"][j]).all()
            i += 1
            checked += 1
    assert checked >= (STEPS - n) * copies
    assert cut > 0  # some chains were cut by an episode end (reset, or the 100-step limit)
    assert np.any(many["terminal"])  # plants end episodes
    assert not counterfactual or np.any(many["reward"] > 0)  # relabelled chains near the goal are paid
    assert np.any(many["discount"] < 0.9**n + 1e-6)  # full n-step segments occur


def test_n_step_resumes_exactly():
    config = load_config(None, [*BASE, "dqn.n_step=4", "agent.counterfactual=true", "dqn.learning_starts=50"])
    a = prepare(config).runner
    a.begin_episode(1)
    a.advance(120)
    state = a.state_dict()
    a.advance(80)
    b = prepare(config).runner
    b.load_state_dict(state)
    b.advance(80)
    ra, rb = a.state[0], b.state[0]
    assert ra.buffer.size == rb.buffer.size
    for k, v in ra.buffer.data.items():
        assert np.array_equal(v[: ra.buffer.size].numpy(), rb.buffer.data[k][: rb.buffer.size].numpy()), k


def test_without_autoreset_the_queue_is_flushed_at_each_block():
    opts = [o for o in BASE if not o.startswith("train.")] + ["train.runs=1", "train.plots=false", "train.episodes=2"]
    config = load_config(None, [*opts, "dqn.n_step=5", "train.steps_per_episode=30"])
    runner = prepare(config).runner
    runner.begin_episode(1)
    runner.advance(30)
    run = runner.state[0]
    moves = sum(int(s["moved"].sum()) for s in run.nstep.steps)
    before = run.buffer.size
    runner.begin_episode(2)  # every copy restarts: the queued moves are stored
    assert not run.nstep.steps
    assert run.buffer.size == before + moves


@pytest.mark.parametrize(
    "override, needle",
    [
        ("dqn.n_step=0", "dqn.n_step = 0 must lie in [1, 100]"),
        ("safety.enabled=true", "learned safety values"),
        ("task.shaping=true", "shaping"),
        ("bonus.kind=rnd", "novelty bonus"),
    ],
)
def test_bad_n_step_settings_are_refused(override, needle):
    n = [] if override.startswith("dqn.n_step") else ["dqn.n_step=3"]
    with pytest.raises(ConfigError) as err:
        load_config(None, [*BASE, *n, override])
    assert "dqn.n_step" in str(err.value) and needle in str(err.value)
    assert "\n" not in str(err.value)
