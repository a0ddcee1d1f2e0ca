"""Comparison runs: local and Ray backends agree, resume runs only what is missing,
failures stay local to their run, malformed specs are rejected with one line.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from deepqsq.cli import main
from deepqsq.compare import backends
from deepqsq.compare.aggregate import TIMING, describe, flatten_summary
from deepqsq.compare.backends import LocalBackend
from deepqsq.compare.run import run_comparison
from deepqsq.compare.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "configs" / "compare").glob("*.yaml"))
TINY_TABULAR = ["train.episodes=6", "train.steps_per_episode=30", "train.plots=false", "train.eval_every=3"]
TINY = [
    "train.episodes=6",
    "train.steps_per_episode=30",
    "dqn.n_envs=2",
    "dqn.learning_starts=10",
    "dqn.batch_size=8",
    "dqn.buffer_size=1000",
]


def write_spec(tmp_path: Path, runs: int = 2, **extra) -> Path:
    spec = {
        "base": str(ROOT / "configs" / "paper" / "example1_stoch_safe.yaml"),
        "runs": runs,
        "set": TINY_TABULAR,
        "variants": [
            {"name": "Q-learning", "set": ["safety.enabled=false"]},
            {"name": "QSQ", "set": ["explore.kind=quantum", "explore.schedule=linear", "explore.start=0.1"]},
        ],
        **extra,
    }
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(spec))  # JSON is YAML
    return path


def learner_metrics(agg: dict) -> dict:
    """The aggregates without the machine-dependent timing metrics."""
    return {v: {m: d for m, d in per.items() if m.split(".")[0] not in TIMING} for v, per in agg.items()}


def test_describe_by_hand():
    d = describe([1.0, 2.0, 3.0, 6.0])
    assert d["n"] == 4 and d["mean"] == 3.0 and d["min"] == 1.0 and d["max"] == 6.0
    sd = math.sqrt(((1 - 3) ** 2 + (2 - 3) ** 2 + 0 + (6 - 3) ** 2) / 3)
    assert d["sd"] == pytest.approx(sd)
    half = 3.182446305284263 * sd / 2  # t_{0.975, 3}
    assert (d["ci95_low"], d["ci95_high"]) == pytest.approx((3 - half, 3 + half))
    one = describe([5.0])
    assert one["mean"] == 5.0 and math.isnan(one["sd"]) and math.isnan(one["ci95_low"])


def test_flatten_summary_names_nested_metrics():
    flat = flatten_summary(
        {
            "unsafe_visits": [12],
            "unsafe_visits_mean": 12.0,
            "values_start_mean": [0.5],
            "safe_horizon_metrics": [{"expected_rounds": 3.5, "horizon": 400}],
            "monte_carlo": [{"p_no_violation": {"estimate": 0.9, "low": 0.8}}],
            "formula": "GF a",
            "_pmax_per_state": [1, 2],
            "plots": ["a.png"],
        }
    )
    assert flat == {
        "unsafe_visits": 12.0,
        "values_start_mean": 0.5,
        "safe_horizon_metrics.expected_rounds": 3.5,
        "safe_horizon_metrics.horizon": 400.0,
        "monte_carlo.p_no_violation.estimate": 0.9,
        "monte_carlo.p_no_violation.low": 0.8,
    }


def test_a_variant_run_equals_that_run_of_a_multi_run_config(tmp_path):
    """Run k of a variant (train.runs=1, seed+k) is run k of the config with all runs."""
    spec = load_spec(write_spec(tmp_path, runs=3))
    outcome = run_comparison(spec, tmp_path / "cmp", LocalBackend(2), progress=False)
    assert not outcome.failed
    # In a fresh process, as the comparison's runs are (this keeps the test independent
    # of what earlier tests left in this process).
    sets = [x for item in [*TINY_TABULAR, "safety.enabled=false", "train.runs=3"] for x in ("--set", item)]
    cmd = [sys.executable, "-m", "deepqsq", "train", str(spec.base), *sets, "--out", str(tmp_path / "t"), "--quiet"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    together = json.loads((tmp_path / "t" / "summary.json").read_text())
    for k in range(3):
        alone = json.loads((tmp_path / "cmp" / "runs" / "q-learning" / f"run-{k}" / "summary.json").read_text())
        assert alone["unsafe_visits"] == [together["unsafe_visits"][k]]
        assert alone["policy_satisfaction"] == [together["policy_satisfaction"][k]]


def test_local_and_ray_backends_give_identical_aggregates(tmp_path):
    pytest.importorskip("ray")
    from deepqsq.compare.backends import RayBackend

    spec = load_spec(write_spec(tmp_path))
    local = run_comparison(spec, tmp_path / "local", LocalBackend(2), progress=False)
    ray = run_comparison(spec, tmp_path / "ray", RayBackend(workers=2), progress=False)
    assert not local.failed and not ray.failed
    assert len(local.executed) == len(ray.executed) == 4
    assert learner_metrics(local.aggregates) == learner_metrics(ray.aggregates)
    a = (tmp_path / "local" / "comparison.csv").read_text().splitlines()[0]
    assert a == (tmp_path / "ray" / "comparison.csv").read_text().splitlines()[0]


def test_failed_and_killed_runs_are_reported_and_rerun_alone(tmp_path, monkeypatch):
    spec = load_spec(write_spec(tmp_path))
    real = backends.worker_command

    def sabotage(config_path, out_dir):
        key = Path(config_path).parent.name
        if key == "q-learning--run-1":
            return [sys.executable, "-c", "import sys; sys.exit('ValueError: deliberate failure')"]
        if key == "qsq--run-0":
            return [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGKILL)"]
        return real(config_path, out_dir)

    monkeypatch.setattr(backends, "worker_command", sabotage)
    out = tmp_path / "cmp"
    first = run_comparison(spec, out, LocalBackend(2), progress=False)
    assert first.failed == {"q-learning/run-1": "ValueError: deliberate failure", "qsq/run-0": "killed by signal 9"}
    assert sorted(first.executed) == ["q-learning/run-0", "qsq/run-1"]
    runs = out / "runs"
    assert (runs / "q-learning" / "run-1.failed").exists() and not (runs / "q-learning" / "run-1").exists()
    md = (out / "comparison.md").read_text()
    assert "deliberate failure" in md and "killed by signal 9" in md and "Q-learning (1 runs)" in md

    monkeypatch.setattr(backends, "worker_command", real)
    second = run_comparison(spec, out, LocalBackend(2), progress=False)
    assert second.skipped == 2 and sorted(second.executed) == ["q-learning/run-1", "qsq/run-0"]
    assert not second.failed and not (runs / "q-learning" / "run-1.failed").exists()
    third = run_comparison(spec, out, LocalBackend(2), progress=False)
    assert third.skipped == 4 and third.executed == []
    clean = run_comparison(spec, tmp_path / "clean", LocalBackend(2), progress=False)
    assert learner_metrics(second.aggregates) == learner_metrics(clean.aggregates)


def test_a_run_made_from_another_config_is_not_mixed_in(tmp_path, capsys):
    path = write_spec(tmp_path, runs=1)
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    spec = json.loads(path.read_text())
    spec["set"] = [*TINY_TABULAR[:-1], "train.eval_every=2"]
    path.write_text(json.dumps(spec))
    assert main(["compare", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "made from another config" in err[0]


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"runs": 0}, "runs must be a positive integer"),
        ({"variants": [{"name": "a", "sett": []}]}, "unknown key 'sett' (did you mean set?)"),
        ({"variant": []}, "unknown key 'variant' (did you mean variants?)"),
        ({"variants": []}, "variants must be a non-empty list"),
        ({"variants": [{"name": "a"}, {"name": "A"}]}, "the same directory name"),
        ({"variants": [{"name": "a", "set": ["safety.bta=1"]}]}, "variant 'a'"),
        ({"variants": [{"name": "a", "set": ["task.formula=GF nothere"]}]}, "variant 'a'"),
        ({"base": "missing.yaml"}, "no such file"),
        ({"variants": [{"name": "..", "set": []}]}, "is reserved"),
        ({"variants": [{"name": "runs", "set": []}]}, "is reserved"),
        ({"variants": [{"name": "a", "set": ["train.seed=3"]}]}, "train.seed is set by the comparison"),
        ({"set": ["train.runs=4"]}, "train.runs is set by the comparison"),
    ],
)
def test_malformed_specs_are_rejected_with_one_line(tmp_path, capsys, change, fragment):
    path = write_spec(tmp_path)
    spec = json.loads(path.read_text()) | change
    path.write_text(json.dumps(spec))
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("deepqsq: error:") and fragment in err[0], err
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--runs", "0"], "--runs must be at least 1"),
        (["--backend", "spark"], "--backend must be local or ray"),
        (["--address", "1.2.3.4:6379"], "--address is for --backend ray"),
        (["--set", "train.runs=2"], "train.runs is set by the comparison"),
    ],
)
def test_bad_arguments(tmp_path, capsys, argv, fragment):
    path = write_spec(tmp_path)
    assert main(["compare", str(path), "--out", str(tmp_path / "cmp"), "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]
    assert not (tmp_path / "cmp").exists()


def test_out_that_is_a_file_and_a_busy_directory(tmp_path, capsys):
    from deepqsq.compare.run import _Lock

    path = write_spec(tmp_path, runs=1)
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["compare", str(path), "--out", str(afile), "--quiet"]) == 2
    assert "not a directory" in capsys.readouterr().err
    busy = tmp_path / "busy"
    busy.mkdir()
    with _Lock(busy):
        assert main(["compare", str(path), "--out", str(busy), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another deepqsq compare is running" in err[0]


def test_stale_scratch_is_not_merged_and_a_failed_variant_keeps_its_row(tmp_path, monkeypatch):
    spec = load_spec(write_spec(tmp_path, runs=1))
    out = tmp_path / "cmp"
    junk = out / ".work" / "q-learning--run-0" / "run"
    junk.mkdir(parents=True)
    (junk / "stale.txt").write_text("left by an interrupted invocation")
    real = backends.worker_command

    def fail_qsq(config_path, out_dir):
        if Path(config_path).parent.name.startswith("qsq--"):
            return [sys.executable, "-c", "import sys; sys.exit('boom')"]
        return real(config_path, out_dir)

    monkeypatch.setattr(backends, "worker_command", fail_qsq)
    outcome = run_comparison(spec, out, LocalBackend(2), progress=False)
    assert not (out / "runs" / "q-learning" / "run-0" / "stale.txt").exists()
    assert not (out / ".work").exists()
    assert outcome.failed == {"qsq/run-0": "boom"}
    rows = (out / "comparison.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["Q-learning", "QSQ"]
    header = rows[0].split(",")
    assert rows[2].split(",")[header.index("unsafe_visits:n")] == "0"


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_every_shipped_spec_runs_end_to_end_with_a_tiny_budget(path, tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", str(path), "--out", str(out), "--runs", "1", "--quiet", "--workers", "2"]
    for item in TINY:
        argv += ["--set", item]
    if "nav" in path.stem:  # Monte Carlo evaluation
        argv += ["--set", "train.eval_episodes=5"]
    assert main(argv) == 0, capsys.readouterr().err
    spec = load_spec(path)
    rows = (out / "comparison.csv").read_text().splitlines()
    assert len(rows) == 1 + len(spec.variants)
    for name in ("learning_curves.png", "unsafe_visits.png", "satisfaction.png", "wall_time.png"):
        assert (out / "plots" / name).stat().st_size > 0
