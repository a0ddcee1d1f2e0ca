"""``dqn.lr_decay_steps`` (from ``dqn.lr_decay_start`` on): the Q-network's Adam learning
rate follows the linear schedule of the run's environment steps, updates use it, and bad
settings are refused."""

from __future__ import annotations

import pytest
from test_nstep import CASES, _options

from deepqsq.config import load_config
from deepqsq.deep.schedule import linear_schedule
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def test_the_schedule_is_linear_then_flat():
    assert linear_schedule(1e-3, 1e-4, 0, 100) == pytest.approx(1e-3)
    assert linear_schedule(1e-3, 1e-4, 50, 100) == pytest.approx(5.5e-4)
    assert linear_schedule(1e-3, 1e-4, 100, 100) == pytest.approx(1e-4)
    assert linear_schedule(1e-3, 1e-4, 10_000, 100) == pytest.approx(1e-4)
    assert linear_schedule(1e-3, 1e-4, 50, 0) == 1e-3  # off


def test_a_late_start_holds_the_rate_then_decays_over_the_span():
    assert linear_schedule(1e-3, 1e-4, 0, 100, begin=300) == pytest.approx(1e-3)
    assert linear_schedule(1e-3, 1e-4, 300, 100, begin=300) == pytest.approx(1e-3)
    assert linear_schedule(1e-3, 1e-4, 350, 100, begin=300) == pytest.approx(5.5e-4)
    assert linear_schedule(1e-3, 1e-4, 400, 100, begin=300) == pytest.approx(1e-4)
    assert linear_schedule(1e-3, 1e-4, 9_000, 100, begin=300) == pytest.approx(1e-4)
    assert linear_schedule(1e-3, 1e-4, 350, 0, begin=300) == 1e-3  # off


@pytest.mark.parametrize("decay, begin", [(0, 0), (150, 0), (100, 100)])
def test_the_optimiser_uses_the_scheduled_rate(decay, begin):
    extra = [f"dqn.lr_decay_steps={decay}", "dqn.lr_end=0.0001"] if decay else []
    extra += [f"dqn.lr_decay_start={begin}"] if begin else []
    config = load_config(
        None,
        _options(
            *CASES["eps"], "dqn.lr=0.001", "dqn.learning_starts=10", "dqn.batch_size=8", "dqn.train_freq=1", *extra
        ),
    )
    runner = prepare(config).runner
    runner.begin_episode(1)
    run = runner.state[0]
    for _ in range(3):
        runner.advance(20)
        steps = run.env_steps
        lr = run.dqn.opt.param_groups[0]["lr"]
        # set before the last vector step's updates, from the steps taken by then
        low = linear_schedule(1e-3, 1e-4, steps, decay, begin)
        high = linear_schedule(1e-3, 1e-4, steps - run.env.n, decay, begin)
        assert low - 1e-12 <= lr <= high + 1e-12
        if not decay or steps - run.env.n <= begin:
            assert lr == 1e-3  # off, or not begun before the last updates
    if decay:
        assert run.env_steps > begin + decay and lr == pytest.approx(1e-4)


@pytest.mark.parametrize(
    "overrides, needle",
    [(["dqn.lr_decay_steps=1000"], "must lie in (0, 1]"), (["dqn.lr_end=0.0001"], "is read only with")],
)
def test_a_decay_without_a_final_rate_or_a_rate_without_a_decay_is_refused(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options(*overrides))
    assert str(err.value).startswith("dqn.lr_end") and needle in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["dqn.lr_decay_start=1000"], "is read only with"),
        (["dqn.lr_decay_steps=1000", "dqn.lr_end=0.0001", "dqn.lr_decay_start=-1"], "must be 0 or more"),
    ],
)
def test_a_late_start_without_a_decay_or_a_negative_start_is_refused(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options(*overrides))
    assert str(err.value).startswith("dqn.lr_decay_start") and needle in str(err.value) and "\n" not in str(err.value)
