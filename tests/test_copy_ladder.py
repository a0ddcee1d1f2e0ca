"""``explore.copy_spread``: the copies of a deep run explore with ε on a geometric ladder
around the schedule's (the factors, the per-row selection against one selection per row,
the ε each copy of a run is given, capped at 1); spread 1 selects as before; settings it
does not apply to are refused with one line."""

from __future__ import annotations

import numpy as np
import pytest
from test_nstep import CASES, _options

import deepqsq.deep.collect as collect
from deepqsq.config import load_config
from deepqsq.errors import ConfigError
from deepqsq.explore.schedules import copy_ladder
from deepqsq.explore.selectors import EGREEDY, select_batch, select_rows
from deepqsq.training.run import prepare


def test_the_ladder_is_geometric_around_the_schedule():
    f = copy_ladder(5, 10.0)
    np.testing.assert_allclose(f, [10, 10**0.5, 1, 10**-0.5, 0.1])
    assert np.exp(np.log(f).mean()) == pytest.approx(1.0)
    assert copy_ladder(1, 10.0).tolist() == [1.0]


def test_a_row_parameter_selects_as_one_selection_per_row():
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(40, 6))
    mask = rng.random((40, 6)) < 0.8
    mask[:, 0] = True
    u = rng.random((40, 2))
    params = rng.random(40)
    table = np.zeros((1, 1, 1))
    got = select_rows(EGREEDY, params, scores, mask, u, table)
    for i in range(40):
        assert got[i] == select_batch(EGREEDY, params[i], scores[i : i + 1], mask[i : i + 1], u[i : i + 1], table)[0]


def test_each_copy_of_a_run_explores_with_its_rung(monkeypatch):
    seen = []

    def spy(kind, params, *rest):
        seen.append(params.copy())
        return select_rows(kind, params, *rest)

    monkeypatch.setattr(collect, "select_rows", spy)
    spread = ["explore.copy_spread=4", "explore.schedule=constant", "explore.start=0.5", "dqn.n_envs=3"]
    run = prepare(load_config(None, _options(*CASES["eps"], "train.max_episode_steps=20", *spread))).runner
    run.begin_episode(1)
    run.advance(5)
    assert len(seen) == 5
    np.testing.assert_allclose(seen[0], [1.0, 0.5, 0.125])  # 0.5 * 4 capped at 1, 0.5, 0.5 / 4
    monkeypatch.setattr(collect, "select_rows", None)  # spread 1 never reaches it
    plain = prepare(load_config(None, _options(*CASES["eps"], "train.max_episode_steps=20"))).runner
    plain.begin_episode(1)
    plain.advance(5)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["explore.copy_spread=0.5"], "must be 1 or more"),
        (["explore.copy_spread=3", "explore.kind=boltzmann"], "for explore.kind egreedy with agent.kind dqn"),
        (["explore.copy_spread=3", "agent.kind=tabular"], "for explore.kind egreedy with agent.kind dqn"),
        (["explore.copy_spread=3", "dqn.n_envs=1"], "a ladder needs several copies"),
    ],
)
def test_a_ladder_where_it_does_not_apply_is_refused_with_one_line(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options("train.max_episode_steps=20", *overrides))
    assert str(err.value).startswith("explore.copy_spread") and needle in str(err.value)
    assert "\n" not in str(err.value)
