"""Training: batch = alone, resume = uninterrupted, configs, command line, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import interrupt_then_checkpoint

from deepqsq.cli import main
from deepqsq.config import dump_yaml, from_dict, load_config
from deepqsq.errors import ConfigError
from deepqsq.training import trainer as trainer_mod
from deepqsq.training.run import prepare, train
from deepqsq.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]


def _tabular_config(path) -> bool:
    """A training config (not a comparison spec) of the tabular learner."""
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    return "variants" not in data and (data.get("agent") or {}).get("kind", "tabular") == "tabular"


CONFIGS = sorted(
    p
    for p in (ROOT / "configs").rglob("*.yaml")
    if "deep" not in p.parts and "compare" not in p.parts and _tabular_config(p)
)  # deep: test_deep.py and test_rm_metric.py (the benchmark's deep configs); compare specs: test_compare.py
TINY = ["train.episodes=4", "train.steps_per_episode=50", "train.runs=2", "train.plots=false"]


def run_episodes(config, episodes):
    prep = prepare(config)
    r = prep.runner
    rows = []
    for ep in range(1, episodes + 1):
        r.begin_episode(ep)
        r.advance(config.train.steps_per_episode // 2)
        r.advance(config.train.steps_per_episode - config.train.steps_per_episode // 2)
        rows.append(r.end_episode())
    return r, rows


@pytest.mark.parametrize("extra", [[], ["safety.update=local", "safety.mode=horizon", "task.shaping=true"]])
def test_a_run_is_the_same_alone_or_in_a_batch(extra):
    base = ["env.kwargs.stochastic=true", "train.steps_per_episode=120", *extra]
    batch, brows = run_episodes(load_config(None, [*base, "train.runs=3", "train.seed=10"]), 30)
    alone, arows = run_episodes(load_config(None, [*base, "train.runs=1", "train.seed=11"]), 30)
    assert np.array_equal(batch.q.q[1], alone.q.q[0])
    assert np.array_equal(batch.safety.qs[1], alone.safety.qs[0])
    for b, a in zip(brows, arows):
        for key in ("unsafe_visits", "return", "rounds", "value_start"):
            assert b[key][1] == a[key][0], key
    assert not np.array_equal(batch.q.q[0], batch.q.q[1])  # the runs really differ


def test_resume_equals_uninterrupted(tmp_path, monkeypatch):
    config = load_config(
        None,
        ["train.runs=2", "train.episodes=6", "train.steps_per_episode=300", "train.plots=false", "train.eval_every=2"],
    )
    full = train(config, tmp_path / "full", progress=False)
    blob = interrupt_then_checkpoint(monkeypatch, config, tmp_path / "cut", calls=9, chunk=70)  # mid-episode
    partial = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert partial["interrupted"] is True
    assert blob["progress"].step > 0  # it stopped mid-episode
    resumed = train(config, tmp_path / "cut", progress=False, resume=blob)
    assert (tmp_path / "cut" / "metrics.csv").read_text() == (tmp_path / "full" / "metrics.csv").read_text()
    evals = (tmp_path / "full" / "evaluations.csv").read_text()
    assert (tmp_path / "cut" / "evaluations.csv").read_text() == evals and len(evals.splitlines()) == 1 + 3 * 2
    for key in ("unsafe_visits", "policy_satisfaction", "value_error", "env_steps"):
        assert resumed[key] == full[key], key


def test_periodic_evaluation_matches_the_final_summary(tmp_path):
    import csv

    config = load_config(
        None, ["train.runs=2", "train.episodes=5", "train.steps_per_episode=200", "train.eval_every=2"]
    )
    summary = train(config, tmp_path / "run", progress=False)
    rows = list(csv.DictReader((tmp_path / "run" / "evaluations.csv").open()))
    assert [int(r["episode"]) for r in rows] == [2, 2, 4, 4, 5, 5]  # every 2nd episode and the last
    last = rows[-2:]
    assert [int(r["env_steps"]) for r in last] == summary["env_steps_per_run"]
    for r, run in zip(last, range(2), strict=True):
        assert float(r["satisfaction"]) == pytest.approx(summary["policy_satisfaction"][run])
        assert float(r["safe_satisfaction"]) == pytest.approx(summary["safe_policy_satisfaction"][run])
        expected = summary["horizon_metrics"][run]["expected_rounds"]
        assert float(r["expected_rounds"]) == pytest.approx(expected)
        assert float(r["pmax"]) == pytest.approx(summary["pmax"])
        assert float(r["max_expected_rounds"]) == pytest.approx(summary["max_expected_rounds"])
    assert "satisfaction.png" in summary["plots"]


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_config_runs_with_a_tiny_budget(path, tmp_path):
    config = load_config(path, TINY)
    summary = train(config, tmp_path / "run", progress=False)
    assert summary["episodes_done"] == 4 and len(summary["unsafe_visits"]) == 2
    assert "pmax" in summary and len(summary["policy_satisfaction"]) == 2
    if summary["pmax_is_zero"]:
        assert "horizon_metrics_mean" in summary
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 4


def test_outputs_and_plots(tmp_path):
    config = load_config(None, ["train.runs=2", "train.episodes=20", "train.steps_per_episode=100"])
    summary = train(config, tmp_path, progress=False)
    for name in ("config.yaml", "metrics.csv", "summary.json", "checkpoint.pkl"):
        assert (tmp_path / name).is_file(), name
    for name in summary["plots"]:
        assert (tmp_path / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = from_dict(yaml.safe_load((tmp_path / "config.yaml").read_text()))
    assert again == config
    data = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "runs",
        "episodes",
        "env_steps",
        "unsafe_visits",
        "unsafe_visits_mean",
        "pmax",
        "policy_satisfaction",
        "value_error",
        "wall_time_s",
        "env_steps_per_s",
    ):
        assert key in data, key
    assert 0 <= data["policy_satisfaction_mean"] <= 1


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="unknown key safety.bta .did you mean safety.beta"):
        load_config(None, ["safety.bta=1"])
    with pytest.raises(ConfigError, match="train.runs = 'x' must be an integer"):
        load_config(None, ["train.runs=x"])
    with pytest.raises(ConfigError, match="explore.start"):
        load_config(None, ["explore.start=2"])
    with pytest.raises(ConfigError, match="agent.alpha"):
        load_config(None, ["agent.learning_rate=power", "agent.alpha=0.4"])
    c = load_config(None, ["train.runs=3"])
    assert from_dict(yaml.safe_load(dump_yaml(c))) == c


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--set", "safety.bta=1"], "unknown key safety.bta"),
        (["--set", "train.episodes=0"], "train.episodes = 0 must be at least 1"),
        (["--set", "train.steps_per_episode=-3"], "must be at least 1"),
        (["--set", "safety.enabled=maybe"], "must be true or false"),
        (["--set", "task.formula=F nowhere"], "never produces"),
        (["--set", "task.unsafe=[zz]"], "task.unsafe label 'zz' does not occur"),
        (["--set", "task.formula=F (a"], "does not parse"),
        (["--set", "env.id=deepqsq/Nope-v0"], "unknown environment"),
        (["--set", "nodots"], "must look like section.key=value"),
    ],
)
def test_train_bad_input(tmp_path, capsys, argv, fragment):
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not out.exists()  # nothing half-written


def test_train_declared_labels(tmp_path, capsys):
    """A model file declares its labels: an undeclared name is an error, a declared label
    that holds nowhere a warning (as in deepqsq pmax)."""
    from conftest import EXPLICIT_DOC

    model = tmp_path / "m.json"
    model.write_text(json.dumps(dict(EXPLICIT_DOC, propositions=["crash"])))
    env = ["--set", f"env.id=explicit:{model}", "--set", "train.episodes=2", "--set", "train.runs=1"]
    for extra, fragment in (
        (["--set", "task.formula=F gaol"], "task.formula uses 'gaol' (did you mean 'goal'?)"),
        (["--set", "task.formula=F goal", "--set", "task.unsafe=[crsh]"], "task.unsafe uses 'crsh' (did you mean"),
    ):
        code = main(["train", "--out", str(tmp_path / "bad"), "--quiet", *env, *extra])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and fragment in err and "(its labels: crash, goal, unsafe)" in err
        assert not (tmp_path / "bad").exists()
    code = main(["train", "--out", str(tmp_path / "ok"), "--quiet", *env, "--set", "task.formula=F goal & G !crash"])
    err = capsys.readouterr().err
    assert code == 0 and err.count("\n") == 1 and "deepqsq: warning: the environment never produces crash" in err


def test_train_bad_files(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: [1, 2\n")
    assert main(["train", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "no checkpoint.pkl" in capsys.readouterr().err
    (tmp_path / "checkpoint.pkl").write_bytes(b"garbage")
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "unreadable checkpoint" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "none")]) == 2


CTRL_C_SETS = [
    "train.runs=2",
    "train.episodes=5",
    "train.steps_per_episode=300",
    "train.plots=false",
    "train.checkpoint_every=2",
]


def _sigint_after(monkeypatch, calls: int, signals: int = 1) -> dict:
    """Make the tabular runner send SIGINT to this very process (its main thread) after its ``calls``-th
    ``advance`` (``signals`` times): a real Ctrl-C at a known point of training."""
    from deepqsq.learners.algorithm1 import TabularRunner

    original = TabularRunner.advance
    seen = {"n": 0}

    def advance(self, steps):
        original(self, steps)
        seen["n"] += 1
        if seen["n"] == calls:
            for _ in range(signals):  # to this thread: handled before pthread_kill returns
                signal.pthread_kill(threading.get_ident(), signal.SIGINT)

    monkeypatch.setattr(TabularRunner, "advance", advance)
    return seen


def _cli(out, *sets):
    return main(["train", "--quiet", "--out", str(out), *(x for kv in sets for x in ("--set", kv))])


def test_ctrl_c_then_resume_matches_uninterrupted(tmp_path, monkeypatch, capsys):
    """A real SIGINT (sent to this process by the runner after a known number of chunks)
    to ``deepqsq train``, then ``--resume``: the same metrics, summary and final tables,
    bit for bit, as a straight run."""
    monkeypatch.setattr(trainer_mod, "CHUNK", 70)  # 300 steps: chunks 70, 70, 70, 70, 20
    assert _cli(tmp_path / "full", *CTRL_C_SETS) == 0
    capsys.readouterr()
    handler = signal.getsignal(signal.SIGINT)
    seen = _sigint_after(monkeypatch, calls=11)  # the first chunk of episode 3
    cut = tmp_path / "cut"
    assert _cli(cut, *CTRL_C_SETS) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--resume {cut}" in err and "Traceback" not in err, err
    assert seen["n"] == 11  # it stopped at once, within the chunk that saw the signal
    assert signal.getsignal(signal.SIGINT) is handler  # the trainer put the old handler back
    blob = Trainer.read_checkpoint(cut)
    assert (blob["progress"].episode, blob["progress"].step) == (3, 70)
    full_rows = (tmp_path / "full" / "metrics.csv").read_text().splitlines()
    assert (cut / "metrics.csv").read_text().splitlines() == full_rows[: 1 + 2 * 2]
    partial = json.loads((cut / "summary.json").read_text())
    assert partial["interrupted"] is True and "pmax" not in partial and partial["episodes_done"] == 2
    monkeypatch.undo()
    monkeypatch.setattr(trainer_mod, "CHUNK", 70)
    assert main(["train", "--quiet", "--resume", str(cut)]) == 0
    assert (cut / "metrics.csv").read_text() == (tmp_path / "full" / "metrics.csv").read_text()
    a = json.loads((cut / "summary.json").read_text())
    b = json.loads((tmp_path / "full" / "summary.json").read_text())
    for key in ("policy_satisfaction", "safe_policy_satisfaction", "unsafe_visits", "value_error", "env_steps"):
        assert a[key] == b[key], key
    done, straight = Trainer.read_checkpoint(cut)["runner"], Trainer.read_checkpoint(tmp_path / "full")["runner"]
    for key in ("q", "count", "value_start"):
        assert np.array_equal(done[key], straight[key]), key
    for key, value in straight["safety"].items():
        assert np.array_equal(done["safety"][key], value), key
    assert done["generators"] == straight["generators"]  # the random streams too


def test_second_ctrl_c_gives_up_at_once(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(trainer_mod, "CHUNK", 10)
    seen = _sigint_after(monkeypatch, calls=3, signals=2)
    sets = ["train.runs=1", "train.episodes=3", "train.steps_per_episode=50", "train.plots=false"]
    assert _cli(tmp_path / "run", *sets) == 130
    err = capsys.readouterr().err
    assert err == "deepqsq: interrupted\n" and seen["n"] == 3  # no checkpoint, no resume hint
    assert not (tmp_path / "run" / "checkpoint.pkl").exists()


def test_ctrl_c_to_the_command_line_process(tmp_path):
    """The real command in its own process: SIGINT once its first periodic checkpoint
    exists (a run that cannot finish first), exit status 130, a checkpoint to resume."""
    sets = ["train.runs=1", "train.episodes=10000000", "train.steps_per_episode=1000", "train.checkpoint_every=1"]
    out = tmp_path / "cut"
    cmd = [sys.executable, "-m", "deepqsq", "train", "--quiet", "--out", str(out)]
    cmd += [x for kv in [*sets, "train.plots=false"] for x in ("--set", kv)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        while not (out / "checkpoint.pkl").exists():  # written inside the training loop
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and f"--resume {out}" in err and "Traceback" not in err, err
    blob = Trainer.read_checkpoint(out)
    assert blob["progress"].episode >= 2 and not blob["progress"].done
    assert json.loads((out / "summary.json").read_text())["interrupted"] is True


def test_paper_epsilon_rule_takes_jumps_at_once():
    config = load_config(None, ["agent.epsilon_actions=paper", "train.runs=1", "train.steps_per_episode=1"])
    prep = prepare(config)
    r = prep.runner
    r.begin_episode(1)
    e0 = int(r.state.e[0])
    assert prep.task.automaton.eps_available[e0].any()
    r.advance(1)
    assert prep.task.automaton.ldgba.deterministic[prep.task.automaton.q[r.state.e[0]]]


@pytest.mark.parametrize(
    "overrides",
    [
        ["safety.update=global"],
        ["safety.update=local", "safety.mode=horizon"],
        ["safety.update=local", "safety.mode=eq20"],
        ["safety.update=local", "safety.mode=one_step"],
        ["agent.kind=dqn", "dqn.n_envs=2", "dqn.learning_starts=20", "dqn.batch_size=16", "safety.refresh_interval=7"],
        pytest.param(
            [
                "env.id=deepqsq/ContinuousNav-v0",
                "task.formula=GF goal1 & G !unsafe",
                "agent.kind=dqn",
                "dqn.n_envs=2",
                "dqn.learning_starts=20",
                "dqn.batch_size=16",
                "train.eval_episodes=5",
            ],
            marks=pytest.mark.slow,  # 20-40 s on 2 cores: Monte Carlo evaluation after every episode
        ),
    ],
    ids=[
        "tabular-global",
        "tabular-local-horizon",
        "tabular-local-eq20",
        "tabular-local-one-step",
        "dqn-grid",
        "dqn-nav",
    ],
)
def test_periodic_evaluation_does_not_change_training(tmp_path, overrides):
    """Evaluating every episode leaves training exactly as without evaluations."""
    base = ["train.runs=2", "train.episodes=6", "train.steps_per_episode=60", "train.plots=false", *overrides]
    train(load_config(None, base), tmp_path / "plain", progress=False)
    train(load_config(None, [*base, "train.eval_every=1"]), tmp_path / "evaluated", progress=False)
    plain = (tmp_path / "plain" / "metrics.csv").read_text()
    assert (tmp_path / "evaluated" / "metrics.csv").read_text() == plain


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        (["safety.network_lr=0.01"], "safety.network_lr = 0.01 is not used by agent.kind: tabular"),
        (["safety.samples=4"], "safety.samples = 4 is not used by agent.kind: tabular"),
        (["agent.kind=dqn", "agent.alpha=0.5"], "agent.alpha = 0.5 is not used by agent.kind: dqn"),
        (["agent.kind=dqn", "safety.noisy_labels=true"], "safety.noisy_labels = True is not used"),
        (["agent.kind=dqn", "agent.epsilon_actions=paper"], "agent.epsilon_actions = paper is not used"),
        (["safety.model=counts"], "safety.model"),
        (["task.max_automaton_states=0"], "task.max_automaton_states"),
    ],
)
def test_keys_the_learner_does_not_read_are_refused(overrides, fragment):
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_kind_scoped_sections_are_not_refused():
    # A comparison switches learners on one base file: dqn.* and quantum.* are simply not read.
    load_config(None, ["dqn.lr=0.01", "quantum.resolution=0.01"])
    load_config(None, ["agent.kind=dqn", "safety.network_lr=0.01"])


def test_monte_carlo_episodes_refused_for_an_exact_model(tmp_path):
    with pytest.raises(ConfigError, match="train.eval_episodes = 5 is not used"):
        prepare(load_config(None, ["train.eval_episodes=5"]))


def test_quickstart_summary_says_what_the_numbers_mean(tmp_path, capsys):
    """The quickstart (recommended Example 1 settings) ends with a plain-words reading:
    values within 0.05 of Pmax and an optimal policy in every run, as the numbers above
    it say; a run with the paper's settings says its values have not converged."""
    assert main(["train", str(ROOT / "configs" / "quickstart.yaml"), "--out", str(tmp_path / "q"), "--quiet"]) == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "q" / "summary.json").read_text())
    words = next(line for line in out.splitlines() if line.startswith("In plain words: "))
    assert summary["value_error_max"] <= 0.05
    assert f"match the exact Pmax within {summary['value_error_max']:.4f}" in words
    assert min(summary["policy_satisfaction"]) == pytest.approx(summary["pmax"])
    assert "optimal in every run" in words
    from deepqsq.training.run import plain_words

    paper = dict(summary, value_error_max=0.87, policy_satisfaction=[1.0, 0.5, 1.0])
    text = " ".join(plain_words(paper))
    assert "off the exact Pmax by up to 0.87" in text and "optimal in 2 of 3 runs" in text


def test_value_map_panels_are_titled_in_words_with_a_legend(tmp_path, monkeypatch):
    """Each value-map panel names its automaton state by the goals still to visit (or
    the commitment still open), and the figure carries the one-line legend."""
    from deepqsq.training import plots

    titles, texts = [], []
    real_heat, real_save = plots._heat, plots._save
    monkeypatch.setattr(
        plots, "_heat", lambda ax, geo, v, title, **k: (titles.append(title), real_heat(ax, geo, v, title, **k))
    )
    monkeypatch.setattr(
        plots, "_save", lambda fig, path: (texts.extend(t.get_text() for t in fig.texts), real_save(fig, path))
    )
    config = load_config(None, ["train.runs=1", "train.episodes=5", "train.steps_per_episode=50"])
    train(config, tmp_path, progress=False)
    assert titles[:3] == ["not committed: an ε-move picks the goal", "to visit: a", "to visit: b"]
    assert titles[3].startswith("exact Pmax")
    assert plots.VALUE_MAP_LEGEND in texts and "\n" not in plots.VALUE_MAP_LEGEND
