"""``train.autoreset``: runs (tabular) and env copies (dqn) restart at once after a
terminal step (or ``train.max_episode_steps``), every finished episode goes to
``episodes.csv``; counted against the steps taken, cut where asked, resumable bit for
bit, off unchanged."""

from __future__ import annotations

import csv

import pytest
from conftest import interrupt_then_checkpoint

from deepqsq.config import load_config
from deepqsq.training.run import train

OFFICE = [
    "env.id=deepqsq/OfficeWorld-v0",
    "task.name=office/t1",
    "task.on_accept=terminate",
    "task.on_violation=terminate",
    "task.r_F=0.9",
    "task.gamma_F=0.9",
    "agent.learning_rate=constant",
    "agent.alpha=0.5",
    "explore.schedule=constant",
    "explore.start=0.2",
    "safety.enabled=false",
    "train.runs=2",
    "train.episodes=6",
    "train.steps_per_episode=500",
    "train.plots=false",
    "train.autoreset=true",
    "train.max_episode_steps=100",
    "agent.q_init=0.2",
]


DQN = [o for o in OFFICE if not o.startswith(("agent.learning_rate", "agent.alpha", "agent.q_init"))] + [
    "agent.kind=dqn",
    "train.steps_per_episode=150",
    "dqn.n_envs=3",
    "dqn.hidden=[32]",
    "dqn.batch_size=32",
    "dqn.learning_starts=64",
]
COPIES = {"tabular": 1, "dqn": 3}
"""Env copies per run: a dqn run's block takes ``steps_per_episode`` steps of each copy."""
KINDS = {"tabular": OFFICE, "dqn": DQN}


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("kind", ["tabular", "dqn"])
def test_every_step_belongs_to_a_logged_episode_or_the_running_one(tmp_path, kind):
    config = load_config(None, KINDS[kind])
    copies, block = COPIES[kind], config.train.steps_per_episode
    train(config, tmp_path / "run", progress=False)
    episodes = _rows(tmp_path / "run" / "episodes.csv")
    metrics = _rows(tmp_path / "run" / "metrics.csv")
    for run in ("0", "1"):
        mine = [e for e in episodes if e["run"] == run]
        assert [int(e["index"]) for e in mine] == list(range(len(mine)))
        total = sum(int(m["env_steps"]) for m in metrics if m["run"] == run)
        assert total == 6 * block * copies  # the runs never wait: every step of every block is taken
        logged = sum(int(e["env_steps"]) for e in mine)
        assert 0 <= total - logged < 100 * copies and int(mine[-1]["env_steps_total"]) == logged
        for e in mine:
            steps, outcome, reward = int(e["steps"]), e["outcome"], float(e["reward"])
            assert 1 <= steps <= 100
            assert (reward > 0) == (outcome == "done")  # the completing step is the only one paid (t1)
            assert outcome != "cut" or steps == 100  # cut only at the limit (a plant may end step 100)
        assert {"failed", "cut"} <= {e["outcome"] for e in mine}
        assert kind == "dqn" or "done" in {e["outcome"] for e in mine}  # a tiny network may not finish t1
    # the per-block returns are the logged rewards of the block (plus the running episode's)
    for m in metrics:
        logged = sum(float(e["reward"]) for e in episodes if e["run"] == m["run"] and e["block"] == m["episode"])
        assert float(m["return"]) >= logged - 1e-12


@pytest.mark.parametrize("kind", ["tabular", "dqn"])
def test_resume_gives_the_same_episode_log(tmp_path, monkeypatch, kind):
    config = load_config(None, KINDS[kind])
    train(config, tmp_path / "full", progress=False)
    blob = interrupt_then_checkpoint(monkeypatch, config, tmp_path / "cut", calls=17, chunk=70)
    assert blob["progress"].step > 0
    train(config, tmp_path / "cut", progress=False, resume=blob)
    for name in ("episodes.csv", "metrics.csv"):
        assert (tmp_path / "cut" / name).read_text() == (tmp_path / "full" / name).read_text(), name


def test_off_writes_no_episode_log_and_waits_after_a_terminal_step(tmp_path):
    over = [o for o in OFFICE if not o.startswith(("train.autoreset", "train.max_episode_steps"))]
    train(load_config(None, over), tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / "episodes.csv").exists()
    metrics = _rows(tmp_path / "run" / "metrics.csv")
    assert any(int(m["env_steps"]) < 500 for m in metrics)  # an episode ended early and the run waited


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--set", "train.max_episode_steps=10"], "train.max_episode_steps = 10 cuts the episodes of train.autoreset"),
        (["--set", "train.autoreset=true", "--set", "train.max_episode_steps=-1"], "train.max_episode_steps = -1"),
        (
            ["--set", "task.name=water/t10", "--set", "env.id=deepqsq/WaterWorld-v0", "--set", "agent.kind=dqn"]
            + ["--set", "safety.enabled=false", "--set", "train.autoreset=true", "--set", "benchmark.metric=rm"],
            "benchmark.optimal = exact: the Water world has no model",
        ),
    ],
)
def test_bad_autoreset_settings_are_one_line_errors(tmp_path, capsys, extra, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()


def test_a_dqn_episode_cut_after_the_task_is_done_is_logged_as_cut(tmp_path):
    """With ``task.on_accept: continue`` (the default) the done state is not terminal:
    a dqn copy's episode ends only at ``train.max_episode_steps`` (``cut``), also when
    the task was done before the cut (random moves on ``F(coffee & F office)``)."""
    drop = ("task.", "explore.start", "train.max_episode_steps", "train.episodes", "train.steps_per_episode")
    over = [o for o in DQN if not o.startswith(drop)]
    over += ["task.formula=F(coffee & F office)", "task.r_F=0.9", "task.gamma_F=0.9", "explore.start=1.0"]
    over += ["train.max_episode_steps=600", "train.steps_per_episode=1200", "train.episodes=1"]
    train(load_config(None, over), tmp_path / "run", progress=False)
    episodes = _rows(tmp_path / "run" / "episodes.csv")
    assert {e["outcome"] for e in episodes} == {"cut"}
    assert any(float(e["reward"]) > 0 for e in episodes)  # some copies did the task before their cut
