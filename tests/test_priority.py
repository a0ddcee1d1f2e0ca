"""``dqn.prioritized``: draws follow the priorities (chi-square against p^alpha / sum), the
importance weights are (N P(i))^-beta over the batch's largest, new transitions get the
largest priority seen, an update writes (|delta| + eps)^alpha back for the slots it drew
(elite rows excepted), the weighted loss is the weighted mean of the per-transition Huber
losses, a run resumes exactly, and bad settings are refused with one line."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.stats import chisquare
from test_elite import elite_config
from test_nstep import _options
from test_return_bound import resume_beside

from deepqsq.config import load_config
from deepqsq.deep.dqn import DQN
from deepqsq.deep.priority import EPS, Priorities
from deepqsq.deep.replay import ReplayBuffer
from deepqsq.deep.update import maybe_update
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def test_draws_follow_the_priorities_and_weights_correct_for_them():
    pri = Priorities(8, alpha=0.5)
    p = np.array([1.0, 4.0, 0.25, 9.0, 2.0, 0.0, 0.0, 0.0])  # raw |delta| + eps, 5 held
    pri.update(np.arange(5), p[:5] - EPS)
    want = p[:5] ** 0.5 / (p[:5] ** 0.5).sum()
    rng = np.random.default_rng(1)
    counts = np.zeros(5)
    for _ in range(400):
        slots, w = pri.draw(5, 64, beta=0.7, rng=rng)
        assert slots.min() >= 0 and slots.max() < 5
        counts += np.bincount(slots, minlength=5)
        iw = (5 * want[slots]) ** -0.7
        np.testing.assert_allclose(w, iw / iw.max(), rtol=1e-5)
    assert chisquare(counts, counts.sum() * want).pvalue > 1e-3
    # an empty-looking slot beyond the held ones is never drawn, and equal priorities weigh 1
    flat = Priorities(4, alpha=0.6)
    flat.added(np.arange(3))
    slots, w = flat.draw(3, 30, beta=1.0, rng=rng)
    assert set(slots.tolist()) == {0, 1, 2} and np.all(w == 1.0)
    slots, w = flat.draw(3, 0, beta=1.0, rng=rng)  # the elite share took the whole batch
    assert slots.shape == w.shape == (0,)


def test_the_sum_tree_holds_the_sums_of_its_leaves_after_repeated_updates():
    pri = Priorities(37, alpha=0.7)  # not a power of two
    rng = np.random.default_rng(2)
    want = np.zeros(37)
    for _ in range(30):
        slots = rng.integers(0, 37, 12)  # repeats: the last error of a slot counts
        td = rng.normal(size=12)
        pri.update(slots, td)
        for s_, t in zip(slots, td, strict=True):
            want[s_] = (abs(t) + EPS) ** 0.7
    np.testing.assert_allclose(pri.p, want)
    for level in range(pri.depth):
        nodes = np.arange(1 << level, 2 << level)
        np.testing.assert_allclose(pri.tree[nodes], pri.tree[2 * nodes] + pri.tree[2 * nodes + 1])
    assert pri.tree[1] == pytest.approx(want.sum())


def test_new_transitions_get_the_largest_priority_and_updates_write_back():
    buf = ReplayBuffer(4, obs_dim=1, n_actions=2, priority_alpha=0.5)
    row = {"obs": np.zeros((1, 1)), "action": np.zeros(1), "next_obs": np.zeros((1, 1)), "next_mask": np.ones((1, 2))}
    for _ in range(3):
        buf.add(**row)
    assert buf.priorities.p[:3].tolist() == [1.0, 1.0, 1.0]
    buf.reprioritize(np.array([0, 2, -1]), np.array([-3.0, 0.01, 99.0]))  # -1: not from the buffer
    np.testing.assert_allclose(buf.priorities.p[:3], [(3 + EPS) ** 0.5, 1.0, (0.01 + EPS) ** 0.5])
    assert buf.priorities.max_p == pytest.approx((3 + EPS) ** 0.5)
    buf.add(**row)
    buf.add(**row)  # wraps onto slot 0
    assert buf.priorities.p[3] == buf.priorities.p[0] == pytest.approx((3 + EPS) ** 0.5)
    batch = buf.sample(6, np.random.default_rng(0), torch.device("cpu"), beta=0.4)
    assert batch.weight.shape == (6,) and batch.slot.shape == (6,) and float(batch.weight.max()) == 1.0


def test_the_weighted_loss_is_the_weighted_mean_of_the_huber_losses():
    torch.manual_seed(0)
    make = lambda: DQN(3, 2, [8], 1e-2, 1.0, 0.0, "hard", 100, 0.005, torch.device("cpu"), seed=3)  # noqa: E731
    a, b = make(), make()
    buf = ReplayBuffer(16, obs_dim=3, n_actions=2, priority_alpha=1.0)
    rng = np.random.default_rng(0)
    buf.add(
        obs=rng.normal(size=(16, 3)),
        action=rng.integers(0, 2, 16),
        reward=rng.normal(size=16) * 3,  # some errors beyond the Huber threshold
        discount=np.full(16, 0.9),
        next_obs=rng.normal(size=(16, 3)),
        next_mask=np.ones((16, 2)),
        terminal=rng.random(16) < 0.3,
    )
    buf.reprioritize(np.arange(16), rng.random(16))
    batch = buf.sample(16, rng, torch.device("cpu"), beta=0.5)
    assert float(batch.weight.min()) < 1.0
    loss = a.update(batch)
    # by hand with b (same initial weights): per-transition Huber, weighted mean
    with torch.no_grad():
        nxt = b.q(batch.next_obs)
        best = nxt.argmax(1, keepdim=True)
        boot = torch.where(batch.terminal, 0.0, b.target(batch.next_obs).gather(1, best).squeeze(1))
        y = torch.maximum(batch.reward + batch.discount * boot, batch.bound)
        q = b.q(batch.obs).gather(1, batch.action.unsqueeze(1)).squeeze(1)
        err = (y - q).abs()
        huber = torch.where(err < 1.0, 0.5 * err**2, err - 0.5)
    assert loss == pytest.approx(float((batch.weight * huber).mean()), rel=1e-5)
    torch.testing.assert_close(a.td_error, y - q)


def _per_config(*extra: str):
    return elite_config("dqn.prioritized=true", "dqn.priority_beta_steps=400", *extra)


def test_a_run_reprioritizes_its_buffer_weighs_elite_rows_one_and_resumes_exactly():
    config = _per_config()
    run = prepare(config).runner
    run.begin_episode(1)
    run.advance(150)
    r = run.state[0]
    pri = r.buffer.priorities
    assert r.bound.elite.size > 0
    held = pri.p[: r.buffer.size]
    assert np.all(held > 0) and len(np.unique(held)) > 10  # written back, not all at max
    batch = r.sample(config.dqn.batch_size, torch.device("cpu"))
    assert (batch.slot == -1).sum() == round(config.dqn.batch_size * config.dqn.elite_fraction)
    assert torch.all(batch.weight[batch.slot == -1] == 1.0)
    b = resume_beside(config, run, 100)
    np.testing.assert_array_equal(b.state[0].buffer.priorities.p, run.state[0].buffer.priorities.p)
    assert b.state[0].buffer.priorities.max_p == run.state[0].buffer.priorities.max_p


def test_updates_write_the_drawn_slots_errors_as_priorities():
    config = _per_config("dqn.gradient_steps=1", "dqn.elite_episodes=0", "dqn.return_bound=false")
    run = prepare(config).runner
    run.begin_episode(1)
    run.advance(120)
    r = run.state[0]
    state = r.rng.bit_generator.state
    batch = r.sample(config.dqn.batch_size, torch.device("cpu"))
    r.rng.bit_generator.state = state
    assert maybe_update(r, config.dqn, torch.device("cpu")) == 1
    td = r.dqn.td_error.numpy()
    last = {int(s): float(t) for s, t in zip(batch.slot, td, strict=True)}  # a repeated slot: its last error
    for s, t in last.items():
        assert r.buffer.priorities.p[s] == pytest.approx((abs(t) + EPS) ** config.dqn.priority_alpha, rel=1e-6)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["dqn.priority_alpha=0.5"], "dqn.priority_alpha = 0.5 is read only with dqn.prioritized"),
        (["dqn.priority_beta_steps=10"], "dqn.priority_beta_steps = 10 is read only with dqn.prioritized"),
        (["dqn.prioritized=true", "dqn.priority_alpha=0"], "dqn.priority_alpha = 0.0 must lie in (0, 1]"),
        (["dqn.prioritized=true", "dqn.priority_beta=1.5"], "dqn.priority_beta = 1.5 must lie in [0, 1]"),
        (["dqn.prioritized=true", "safety.enabled=true"], "dqn.prioritized = true: learned safety values"),
    ],
)
def test_bad_priority_settings_are_refused_with_one_line(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options("train.max_episode_steps=20", *overrides))
    assert needle in str(err.value) and "\n" not in str(err.value)
