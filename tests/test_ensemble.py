"""``dqn.ensemble: K``: K Q-networks act and bootstrap by their mean, each member
regresses to the common Double DQN target, a run with an ensemble trains and resumes
exactly, and bad sizes are refused with one line."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from test_nstep import CASES, _options
from test_return_bound import resume_beside

from deepqsq.config import load_config
from deepqsq.deep.dqn import DQN, double_dqn_targets
from deepqsq.deep.networks import DuelingQ, EnsembleQ
from deepqsq.deep.replay import Batch
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def _batch(n: int = 6, d: int = 3, u: int = 2, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    obs = torch.rand(n, d, generator=g)
    return Batch(
        obs=obs,
        action=torch.randint(0, u, (n,), generator=g),
        reward=torch.rand(n, generator=g),
        discount=torch.full((n,), 0.9),
        next_obs=torch.rand(n, d, generator=g),
        next_mask=torch.tensor([[True, True], [True, False]] * (n // 2)),
        terminal=torch.tensor([False, True] * (n // 2)),
        env_move=torch.ones(n, dtype=torch.bool),
        displacement=torch.zeros(n, 2),
        disp_class=torch.zeros(n, dtype=torch.int64),
        safe_next=torch.ones(n),
        bound=torch.full((n,), float("-inf")),
    )


def test_the_ensemble_is_the_mean_of_its_members():
    torch.manual_seed(1)
    nets = [DuelingQ(3, (8, 8), 4) for _ in range(3)]
    x = torch.rand(5, 3)
    with torch.no_grad():
        each = torch.stack([copy.deepcopy(n)(x) for n in nets])
        ens = EnsembleQ(nets)
        np.testing.assert_allclose(ens.members(x).numpy(), each.numpy(), rtol=1e-6)
        np.testing.assert_allclose(ens(x).numpy(), each.mean(0).numpy(), rtol=1e-6)
    assert len(list(ens.parameters())) == 3 * len(list(nets[0].parameters()))


@pytest.mark.parametrize("k", [1, 3])
def test_each_member_regresses_to_the_target_of_the_means(k):
    dqn = DQN(3, 2, (16,), 1e-2, 1.0, 0.0, "soft", 1, 0.3, torch.device("cpu"), seed=4, ensemble=k)
    assert isinstance(dqn.q, EnsembleQ) == (k > 1)
    for _ in range(5):  # the target copy drifts from the online networks
        dqn.update(_batch(seed=9))
    batch = _batch()
    members = dqn.q.nets if k > 1 else [dqn.q]
    targets = dqn.target.nets if k > 1 else [dqn.target]
    with torch.no_grad():
        mean_online = torch.stack([m(batch.next_obs) for m in members]).mean(0)
        mean_target = torch.stack([m(batch.next_obs) for m in targets]).mean(0)
        y = double_dqn_targets(mean_online, mean_target, batch.next_mask, batch.reward, batch.discount, batch.terminal)
        qs = [m(batch.obs)[torch.arange(6), batch.action] for m in members]
        expected = np.mean([torch.nn.functional.huber_loss(q, y).item() for q in qs])
        np.testing.assert_allclose(dqn.values(batch.obs).numpy(), torch.stack([m(batch.obs) for m in members]).mean(0))
    before = [[p.detach().clone() for p in m.parameters()] for m in members]
    loss = dqn.update(batch)
    assert loss == pytest.approx(expected, rel=1e-5)
    np.testing.assert_allclose(dqn.td_error.numpy(), (y - torch.stack(qs).mean(0)).numpy(), rtol=1e-5, atol=1e-7)
    for m, old in zip(members, before, strict=True):  # every member learns
        assert any(not torch.equal(p, o) for p, o in zip(m.parameters(), old, strict=True))


def test_the_members_start_apart_and_a_run_acts_by_their_mean():
    config = load_config(
        None, _options(*CASES["eps"], "dqn.learning_starts=20", "train.max_episode_steps=20", "dqn.ensemble=3")
    )
    runner = prepare(config).runner
    runner.begin_episode(1)
    run = runner.state[0]
    first, second = (list(m.parameters())[0] for m in run.dqn.q.nets[:2])
    assert not torch.equal(first, second)
    runner.advance(120)
    obs = run.product.observe()
    with torch.no_grad():
        each = torch.stack([m(torch.as_tensor(obs)) for m in run.dqn.q.nets]).numpy()
    assert np.abs(each[0] - each[1]).max() > 1e-4
    np.testing.assert_allclose(run.q(obs), each.mean(0), rtol=1e-5, atol=1e-7)


def test_a_run_with_an_ensemble_resumes_exactly():
    config = load_config(
        None, _options(*CASES["eps"], "dqn.learning_starts=20", "train.max_episode_steps=20", "dqn.ensemble=2")
    )
    a = prepare(config).runner
    a.begin_episode(1)
    a.advance(60)
    resume_beside(config, a, 60)


@pytest.mark.parametrize("k", [0, 17])
def test_a_bad_ensemble_size_is_refused_with_one_line(k):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options(f"dqn.ensemble={k}"))
    assert str(err.value).startswith("dqn.ensemble") and "[1, 16]" in str(err.value) and "\n" not in str(err.value)
