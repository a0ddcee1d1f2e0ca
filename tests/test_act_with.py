"""``dqn.act_with: target``: the run acts by (and is evaluated by) the target network's
values; ``online`` is unchanged; a bad value is refused with one line."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_nstep import CASES, _options

from deepqsq.config import load_config
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def _run(*extra: str):
    config = load_config(None, _options(*CASES["eps"], "dqn.learning_starts=20", "train.max_episode_steps=20", *extra))
    run = prepare(config).runner
    run.begin_episode(1)
    run.advance(120)
    return run.state[0]


def test_the_run_acts_by_the_target_network_with_act_with_target():
    r = _run("dqn.act_with=target", "dqn.tau=0.05")
    obs = r.product.observe()
    t = torch.as_tensor(obs)
    with torch.no_grad():
        target, online = r.dqn.target(t).numpy(), r.dqn.q(t).numpy()
    assert np.abs(target - online).max() > 1e-4  # the two differ after 120 steps of updates
    np.testing.assert_array_equal(r.q(obs), target)
    np.testing.assert_array_equal(r.scores(obs), target)
    plain = _run("dqn.tau=0.05")
    o = plain.product.observe()
    with torch.no_grad():
        np.testing.assert_array_equal(plain.q(o), plain.dqn.q(torch.as_tensor(o)).numpy())


def test_a_bad_act_with_is_refused_with_one_line():
    with pytest.raises(ConfigError) as err:
        load_config(None, _options("train.max_episode_steps=20", "dqn.act_with=average"))
    assert "dqn.act_with" in str(err.value) and "\n" not in str(err.value)
