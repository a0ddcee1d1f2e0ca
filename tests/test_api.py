"""The Python API: deepqsq.train, its result, callbacks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepqsq.cli import main


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the README runs as written (from the repository root);
    the own-environment example, which trains and saves models, runs with its checks in
    tests/test_agents.py::test_readme_own_env_example_runs (in a temporary directory)."""
    import re

    root = Path(__file__).resolve().parents[1]
    found = re.findall(
        r"(<!-- readme-example: own-env -->\n)?```python\n(.*?)```", (root / "README.md").read_text(), flags=re.S
    )
    blocks = [code for marker, code in found if not marker]
    assert len(blocks) >= 2 and len(found) == len(blocks) + 1
    monkeypatch.chdir(root)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_train_matches_the_command_line(tmp_path):
    import deepqsq

    over = ["train.runs=2", "train.episodes=30", "train.steps_per_episode=50", "train.plots=false"]
    result = deepqsq.train(None, tmp_path / "api", overrides=over)
    assert main(["train", "--out", str(tmp_path / "cli"), "--quiet", *sum((["--set", o] for o in over), [])]) == 0
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert result.summary["unsafe_visits"] == cli["unsafe_visits"]
    assert result.summary["policy_satisfaction"] == cli["policy_satisfaction"]
    assert result.metrics["unsafe_visits"].shape == (2, 30)
    assert result.metrics["unsafe_visits"].sum(axis=1).tolist() == cli["unsafe_visits"]
    from deepqsq import policy_satisfaction

    sats = [policy_satisfaction(result.product, p).probability for p in result.policy()]
    assert sats == pytest.approx(cli["policy_satisfaction"], abs=1e-9)
    # A Config object and a mapping give the same run.
    again = deepqsq.train(result.config, tmp_path / "again")
    assert again.summary["unsafe_visits"] == cli["unsafe_visits"]


SMALL = ["train.runs=2", "train.episodes=12", "train.steps_per_episode=60", "train.plots=false"]


class Recorder:
    """A callback that keeps everything it is shown."""

    def __init__(self):
        self.calls, self.episodes, self.env_steps, self.evaluations, self.summary = [], [], [], [], None

    def on_training_start(self, info):
        self.calls.append("start")
        self.info = info

    def on_episode_end(self, episode, stats, env_steps):
        self.episodes.append((episode, {k: v.copy() for k, v in stats.items()}))
        self.env_steps.append(env_steps.copy())

    def on_evaluation(self, episode, rows):
        self.evaluations.append((episode, rows))

    def on_training_end(self, summary):
        self.calls.append("end")
        self.summary = summary


def _recorder():
    import deepqsq

    return type("Rec", (Recorder, deepqsq.Callback), {})()


def test_callbacks_see_what_the_files_hold_and_change_nothing(tmp_path):
    import csv

    import numpy as np

    import deepqsq

    over = [*SMALL, "train.eval_every=4", "safety.enabled=true"]
    plain = deepqsq.train(None, tmp_path / "plain", overrides=over)
    rec = _recorder()
    result = deepqsq.train(None, tmp_path / "cb", overrides=over, callbacks=[rec])
    assert rec.calls == ["start", "end"]
    assert rec.info.learner is result.learner and rec.info.first_episode == 1
    assert [e for e, _ in rec.episodes] == list(range(1, 13))
    for name, per_run in result.metrics.items():  # per episode, the metrics.csv rows
        shown = np.array([stats[name] for _, stats in rec.episodes], dtype=float).T
        assert np.array_equal(shown, per_run), name
    assert np.array_equal(rec.env_steps[-1], np.array(result.summary["env_steps_per_run"]))
    rows = list(csv.DictReader((tmp_path / "cb" / "evaluations.csv").open()))
    assert [e for e, _ in rec.evaluations] == [4, 8, 12]
    flat = [row for _, rs in rec.evaluations for row in rs]
    assert [float(r["satisfaction"]) for r in rows] == pytest.approx([r["satisfaction"] for r in flat])
    assert rec.summary == json.loads((tmp_path / "cb" / "summary.json").read_text())
    # Training is the same with and without the callback.
    assert result.summary["unsafe_visits"] == plain.summary["unsafe_visits"]
    assert np.array_equal(result.policy(safe=True), plain.policy(safe=True))


def test_save_and_load_restore_the_learner(tmp_path):
    import numpy as np

    import deepqsq
    from deepqsq.errors import ConfigError
    from deepqsq.exact import policy_satisfaction

    result = deepqsq.train(None, tmp_path / "run", overrides=[*SMALL, "safety.enabled=true"])
    saved = result.save(tmp_path / "copy")
    loaded = deepqsq.TrainingResult.load(saved)
    assert loaded.summary == result.summary
    for name in result.metrics:
        assert np.array_equal(loaded.metrics[name], result.metrics[name])
    for safe in (False, True):
        assert np.array_equal(loaded.policy(safe=safe), result.policy(safe=safe))
    assert np.array_equal(loaded.values(), result.values())
    sats = [policy_satisfaction(loaded.product, p).probability for p in loaded.policy()]
    assert sats == pytest.approx(result.summary["policy_satisfaction"], abs=1e-9)
    with pytest.raises(ConfigError, match="no checkpoint"):
        deepqsq.TrainingResult.load(tmp_path / "nowhere")


def test_tensorboard_logger_writes_the_metrics(tmp_path, capsys):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    over = [*SMALL, "train.eval_every=6", "train.tensorboard=true"]
    assert main(["train", "--out", str(tmp_path / "run"), "--quiet", *sum((["--set", o] for o in over), [])]) == 0
    acc = EventAccumulator(str(tmp_path / "run" / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/unsafe_visits", "train/return", "eval/satisfaction", "summary/pmax"} <= tags
    unsafe = acc.Scalars("train/unsafe_visits")
    assert len(unsafe) == 12
    rows = [line.split(",") for line in (tmp_path / "run" / "metrics.csv").read_text().splitlines()]
    col = rows[0].index("unsafe_visits")
    per_episode = [
        sum(float(r[col]) for r in rows[1:] if int(r[1]) == ep) / 2 for ep in range(1, 13)
    ]  # the mean over the two runs
    assert [s.value for s in unsafe] == pytest.approx(per_episode)
    steps = [s.step for s in unsafe]
    assert steps == sorted(steps) and steps[-1] > 0


def test_learners_implement_the_contract():
    from deepqsq.config import load_config
    from deepqsq.learners.base import Learner
    from deepqsq.training.run import prepare

    for kind in ("tabular", "dqn"):
        learner = prepare(load_config(None, [f"agent.kind={kind}", "train.runs=1"])).runner
        assert isinstance(learner, Learner), kind


def test_monte_carlo_agrees_with_exact_evaluation(tmp_path):
    """The shared rollout path against the exact horizon metrics of the same policy."""
    from scipy import stats

    import deepqsq
    from deepqsq.exact import horizon_metrics
    from deepqsq.learners.evaluation import monte_carlo

    result = deepqsq.train(None, tmp_path / "run", overrides=[*SMALL, "safety.enabled=true"])
    horizon = 60
    for safe in (False, True):
        mc = monte_carlo(result.learner, episodes=4000, horizon=horizon, safe=safe)
        for r, pol in enumerate(result.policy(safe=safe)):
            exact = horizon_metrics(result.product, pol, horizon).as_dict()
            for key in ("p_no_violation", "p_round_before_violation"):
                p, n = exact[key], mc[r]["episodes"]
                k = round(mc[r][key]["estimate"] * n)
                assert stats.binomtest(k, n, min(max(p, 1e-12), 1 - 1e-12)).pvalue > 1e-4, (safe, r, key, k / n, p)
            expected = exact["expected_rounds"]
            assert mc[r]["mean_rounds"] == pytest.approx(expected, abs=0.05 + 0.1 * expected)
