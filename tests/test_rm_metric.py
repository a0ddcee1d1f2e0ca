"""The Reward Machines benchmark's metric on a hand-made episode log."""

from __future__ import annotations

import numpy as np
import pytest

from deepqsq.benchmarks.rm_metric import (
    OPTIMAL,
    SETTINGS,
    Setting,
    first_reaching,
    percentiles,
    read_summary,
    steps_to_level,
    tail_mean,
    tick_values,
)

SMALL = Setting(window=2, total_steps=100, ticks=10)  # ticks of 10 steps


def _rm_benchmark():
    """``scripts/rm_benchmark.py`` as a module: it reads the run and comparison
    directories (``load_runs``, ``load_comparison``) for :mod:`deepqsq.benchmarks.report`."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "rm_benchmark.py"
    spec = importlib.util.spec_from_file_location("rm_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_tick_values_by_hand():
    # (length, reward); optimal 0.25, so a 4-step success is worth 1.0
    log = [(4, 0), (4, 1), (4, 1), (6, 0), (2, 1), (25, 1), (50, 0), (10, 1)]
    lengths, rewards = zip(*log, strict=True)
    got = tick_values(lengths, rewards, 0.25, SMALL)
    # ep 3 ends at 12: tick 0 gets mean(0, 1) before it joins; ep 5 ends exactly at 20:
    # it joins (value 2.0, window [0, 2]) and fills tick 1; ep 6 ends at 45: tick 3 gets
    # mean(0, 2); ep 7 ends at 95: tick 8 gets mean(2, 0.16); ep 8 ends at 105: tick 9
    # gets mean(0.16, 0).
    want = [0.5, 1.0, None, 1.0, None, None, None, None, 1.08, 0.08]
    assert [None if v is None else pytest.approx(v) for v in got] == want


def test_tasks_cycle_through_their_optima():
    got = tick_values([5, 5, 5], [1, 1, 1], [0.2, 0.1], Setting(window=3, total_steps=100, ticks=10))
    # values 1.0 and 2.0 (task 2's optimum is half); ep 2 ends exactly at 10, joins first
    # and fills tick 0; ep 3 (task 1 again) ends at 15, inside tick 1: nothing more
    assert got[0] == pytest.approx(1.5) and got[1:] == [None] * 9


def test_percentiles_and_thresholds():
    curves = [[0.5, 0.9, None, 1.0], [0.7, 0.95, 0.9, 1.0], [0.6, 1.0, 0.8, 0.9]]
    setting = Setting(window=1, total_steps=4000, ticks=4)
    rows = percentiles(curves, setting)
    assert [r[0] for r in rows] == [1.0, 2.0, 4.0]  # tick 3 is missing from one run
    assert rows[0][1:] == pytest.approx((0.55, 0.6, 0.65))
    assert first_reaching(rows, 0.95) == 2000.0 and first_reaching(rows, 1.01) is None
    assert tail_mean(rows, 4000) == pytest.approx(1.0)  # (3,600, 4,000]: the last tick
    assert tail_mean(rows, 2000) == pytest.approx(0.95) and tail_mean(rows, 3000) is None
    assert tail_mean([(1.0, 0, 0.4, 0), (9.5, 0, 0.6, 0), (10.0, 0, 0.8, 0)], 10_000) == pytest.approx(0.7)
    assert steps_to_level(curves[0], setting, 0.9) == 2000 and steps_to_level(curves[0], setting, 1.5) is None


def test_published_settings_and_constants():
    assert SETTINGS["office-single"] == Setting(100, 100_000, 100) and SETTINGS["craft"].window == 1000
    assert OPTIMAL["office"]["M1"][2] == 0.031344625839253674  # Office t3, the single task
    assert len(OPTIMAL["craft"]) == 11 and all(len(v) == 10 for v in OPTIMAL["craft"].values())
    assert read_summary("1.0\t0.1\t0.2\t0.3\nnoise\n2.0 0.4 0.5 0.6\n") == [(1.0, 0.1, 0.2, 0.3), (2.0, 0.4, 0.5, 0.6)]


# ------------------------------------------------ the optimum, computed exactly
def test_the_exact_optimum_on_a_corridor_by_hand():
    """``S . a``: the optimal policy goes right; ε = 0.1 over the four actions gives
    right 0.925, left 0.025, stay 0.05 (up, down into the border). ``E[1 / L]`` by a
    plain recursion over (cell, step)."""
    import gymnasium as gym

    import envs  # noqa: F401
    from deepqsq.benchmarks.optimal import optimal_reward_per_step
    from deepqsq.tasks import RewardMachine

    model = gym.make("deepqsq/GridWorld-v0", layout="S . a").unwrapped.model
    rm = RewardMachine.parse("0\n[1]\n(0,0,'!a',ConstantRewardFunction(0))\n(0,1,'a',ConstantRewardFunction(1))")
    got = optimal_reward_per_step(model, rm, epsilon=0.1)
    move = {+1: 0.925, -1: 0.025, 0: 0.05}
    dist, want = {0: 1.0}, 0.0
    for t in range(1, 400):
        nxt = {}
        for cell, mass in dist.items():
            for d, q in move.items():
                c = min(max(cell + d, 0), 2)
                if c == 2:
                    want += mass * q / t
                else:
                    nxt[c] = nxt.get(c, 0.0) + mass * q
        dist = nxt
    assert got.length == 2 and got.value == pytest.approx(want, abs=1e-12) and got.bound < 1e-12


@pytest.mark.parametrize("index", range(4))
def test_the_exact_optimum_reproduces_the_published_office_constants(index):
    """With the published reward for a step onto a plant (``fall_off_pays``) the exact
    value agrees with the published Monte Carlo estimate (250,000 episodes per task:
    a standard error of about 1e-4 relative to it); with plants ending the episode
    unpaid, ours, it is 23-29% lower."""
    import gymnasium as gym

    import envs  # noqa: F401
    from deepqsq.benchmarks.optimal import optimal_reward_per_step
    from deepqsq.tasks import RewardMachine, get_task
    from deepqsq.tasks.registry import OFFICE_LETTERS

    model = gym.make("deepqsq/OfficeWorld-v0").unwrapped.model
    rm = RewardMachine.parse(get_task(f"office/t{index + 1}").machine, OFFICE_LETTERS)
    published = OPTIMAL["office"]["M1"][index]
    bug = optimal_reward_per_step(model, rm, fall_off_pays=True)
    ours = optimal_reward_per_step(model, rm)
    assert bug.value == pytest.approx(published, rel=3e-3) and bug.bound < 1e-12
    assert 0.70 < ours.value / published < 0.78
    assert (bug.length, ours.length) == [(11, 15), (23, 29), (23, 29), (25, 30)][index]


@pytest.mark.parametrize("map_index", [1, 6, 10])
def test_the_exact_optimum_reproduces_the_published_craft_constants(map_index):
    import gymnasium as gym

    import envs  # noqa: F401
    from deepqsq.benchmarks.optimal import optimal_reward_per_step
    from deepqsq.tasks import RewardMachine, get_task

    model = gym.make("deepqsq/CraftWorld-v0", map=map_index).unwrapped.model
    rm = RewardMachine.parse(get_task("craft/t10").machine)
    got = optimal_reward_per_step(model, rm)
    assert got.value == pytest.approx(OPTIMAL["craft"][f"M{map_index}"][9], rel=2e-3) and got.bound < 1e-12


# --------------------------------------------------- the benchmark config, end to end
def test_the_office_benchmark_config_runs_and_reports_the_metric(tmp_path):
    import csv
    import json

    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.runs=2", "train.episodes=12", "train.steps_per_episode=500"]
    train(load_config("configs/benchmarks/office_t3.yaml", over), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["normalized_optimal"] == pytest.approx(0.02228023860880931, rel=1e-9)
    assert summary["normalized_setting"] == {"window": 100, "total_steps": 6000, "ticks": 100}
    assert len(summary["normalized_reward"]) == 2 and set(summary["steps_to_normalized"]) == {"0.9", "0.95"}
    with open(tmp_path / "run" / "normalized.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and {r["run"] for r in rows} == {"0", "1"}
    last = [float([r for r in rows if r["run"] == run][-1]["normalized_reward"]) for run in ("0", "1")]
    assert last == pytest.approx(summary["normalized_reward"])


def test_a_falloff_task_is_normalised_by_the_published_readings_optimum(tmp_path):
    """``office/t3-falloff`` (a plant pays, as published): the exact optimum the run
    divides by is the published constant's, and the run's number is the task's."""
    import json

    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.episodes=2", "train.steps_per_episode=200", "task.name=office/t3-falloff"]
    train(load_config("configs/benchmarks/office_t3.yaml", over), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    t2, t3 = OPTIMAL["office"]["M1"][1:3]
    assert summary["normalized_optimal"] == pytest.approx(t3, rel=1.2e-3)
    assert abs(summary["normalized_optimal"] - t3) < abs(summary["normalized_optimal"] - t2)  # t3's, not t2's
    assert summary["normalized_optimal"] > 0.02228023860880931 * 1.25  # above ours: shorter completions
    published = load_config("configs/benchmarks/office_t3.yaml", [*over, "benchmark.optimal=published"])
    train(published, tmp_path / "pub", progress=False)
    pub = json.loads((tmp_path / "pub" / "summary.json").read_text())
    assert pub["normalized_optimal"] == OPTIMAL["office"]["M1"][2]


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--set", "benchmark.metric=rm"], "benchmark.metric = rm reads the episode log of train.autoreset"),
        (
            ["--set", "benchmark.metric=rm", "--set", "train.autoreset=true"],
            "benchmark.metric = rm needs a task of the registry's office, craft or water suite",
        ),
    ],
)
def test_bad_benchmark_settings_are_one_line_errors(tmp_path, capsys, extra, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()


def test_the_craft_benchmark_config_runs_and_reports_the_metric(tmp_path):
    import json

    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.runs=1", "train.episodes=2", "train.steps_per_episode=2000", "env.kwargs={map: 4}"]
    train(load_config("configs/benchmarks/craft_t10.yaml", over), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["normalized_optimal"] == pytest.approx(OPTIMAL["craft"]["M4"][9], rel=2e-3)
    assert summary["normalized_setting"] == {"window": 100, "total_steps": 4000, "ticks": 200}
    assert (tmp_path / "run" / "episodes.csv").exists() and len(summary["normalized_reward"]) == 1


def test_the_interquartile_mean_and_its_interval():
    pytest.importorskip("rliable")
    from deepqsq.benchmarks.rm_metric import iqm_interval

    iqm, low, high = iqm_interval([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]], reps=500)
    assert iqm == pytest.approx(4.5)  # the mean of the middle half of 1..8
    assert low <= iqm <= high and high - low > 0
    # the same seed gives the same interval (rliable resamples with numpy's global
    # generator), and the caller's global generator is left as it was
    finals = [[0.93, 0.806, 0.826], [0.927, 0.761, 0.908], [0.947, 0.966, 0.981]]
    np.random.seed(1)
    a = iqm_interval(finals, reps=300)
    np.random.seed(2)
    b = iqm_interval(finals, reps=300)
    assert a == b
    np.random.seed(5)
    first = np.random.rand()
    np.random.seed(5)
    iqm_interval(finals, reps=300)
    assert np.random.rand() == first


def test_the_published_curves_give_the_published_thresholds():
    from pathlib import Path

    import deepqsq.benchmarks as bench

    folder = Path(bench.__file__).parent / "published"
    want = {
        "office-single-crm": 22_000,
        "office-single-ql": 50_000,
        "craft-single-crm": 770_000,
        "water-single-crm": 860_000,
    }
    for name, steps in want.items():
        rows = read_summary((folder / f"{name}.txt").read_text())
        assert first_reaching(rows, 0.95) == steps, name
    assert first_reaching(read_summary((folder / "craft-single-hrm.txt").read_text()), 0.95) is None


def test_the_water_normaliser_is_the_best_completed_episode_and_the_deep_budget_counts_copies():
    """``benchmark.optimal: best`` divides by 1 / the shortest completed episode of the
    directory's runs (the published Water export's best reward per step); a run with no
    completion divides by 1 (every value 0); a dqn run's budget is episodes x
    steps_per_episode x dqn.n_envs env steps."""
    from deepqsq.benchmarks.rm_metric import best_reward_per_step, budget_steps
    from deepqsq.config import load_config

    runs = [
        [[0, 1, 0, 40, 40, 0.0, "failed", 40], [0, 1, 1, 120, 120, 0.99, "done", 160]],
        [[1, 1, 0, 90, 90, 0.99, "done", 90], [1, 2, 1, 600, 600, 0.0, "cut", 690]],
    ]
    assert best_reward_per_step(runs) == pytest.approx(1 / 90)
    assert best_reward_per_step([[r for r in runs[0] if r[6] != "done"]]) == 1.0
    water = load_config("configs/benchmarks/water_t10.yaml")
    assert budget_steps(water) == 100 * 625 * 32 == 2_000_000
    assert budget_steps(load_config("configs/benchmarks/craft_t10.yaml")) == 2_000_000


@pytest.mark.parametrize("name", ["water_t10", "water_t10_falloff"])
def test_the_water_benchmark_config_runs_and_reports_the_metric(tmp_path, name):
    """A tiny budget of ``configs/benchmarks/water_t10.yaml`` (and of the published
    reading's ``water_t10_falloff.yaml``): deep autoreset fills episodes.csv, the metric
    divides by the best completed episode (or 1 if none) and the summary holds the
    interface keys."""
    import csv
    import json

    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.episodes=2", "train.steps_per_episode=40", "dqn.n_envs=4", "dqn.learning_starts=64"]
    over += ["dqn.batch_size=32", "train.eval_episodes=5"]
    train(load_config(f"configs/benchmarks/{name}.yaml", over), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["normalized_setting"] == {"window": 100, "total_steps": 320, "ticks": 200}
    assert len(summary["normalized_reward"]) == 1 and set(summary["steps_to_normalized"]) == {"0.9", "0.95"}
    with open(tmp_path / "run" / "episodes.csv") as f:
        episodes = list(csv.DictReader(f))
    assert episodes and all(e["outcome"] in ("done", "failed", "cut") for e in episodes)
    done = [int(e["env_steps"]) for e in episodes if e["outcome"] == "done"]
    assert summary["normalized_optimal"] == pytest.approx(1 / min(done) if done else 1.0)


def test_the_report_pools_a_comparison_by_learner_and_renormalizes_water(tmp_path):
    """:mod:`deepqsq.benchmarks.report`: a compare directory's variants ``"<learner> /
    M<map>"`` pool by learner (strata: maps); Water curves are redrawn over the best
    episode of the map across every learner; the script prints the table (a second
    learner from run directories with ``--runs``) and exits 2 with one line on a
    directory without the metric or a ``--runs`` without directories."""
    import shutil
    import subprocess
    import sys

    from deepqsq.benchmarks import report
    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.runs=1", "train.episodes=4", "train.steps_per_episode=500"]
    train(load_config("configs/benchmarks/office_t3.yaml", over), tmp_path / "one", progress=False)
    cmp = tmp_path / "cmp"
    names = ["A / M1", "A / M2", "B / M1"]
    for slug in ("a-m1", "a-m2", "b-m1"):
        for k in range(2):
            shutil.copytree(tmp_path / "one", cmp / "runs" / slug / f"run-{k}")
    (cmp / "spec.yaml").write_text("variants:\n" + "".join(f"  - name: {n}\n    set: []\n" for n in names))
    groups = _rm_benchmark().load_comparison(cmp)
    assert sorted(groups) == ["A", "B"] and len(groups["A"]) == 4 and len(groups["B"]) == 2
    res = report.summarize("A", groups["A"])
    assert res.rows and all(r[1] == r[2] == r[3] for r in res.rows)  # four copies of one run
    text = report.table([res], {})
    assert text.splitlines()[2].startswith("| A | 4 |")

    setting = Setting(2, 400, 4)
    a = report.RunLog(tmp_path, 0, 1, setting, [], [50, 100, 100, 100], [0.0, 1.0, 1.0, 1.0])
    b = report.RunLog(tmp_path, 0, 1, setting, [], [80, 80, 80, 80, 80], [1.0, 1.0, 1.0, 1.0, 1.0])
    best = report.renormalize_best({"a": [a], "b": [b]})
    assert best == {1: pytest.approx(1 / 80)}
    # a's completions (1/100 per step) over b's best (1/80): 0.8 once the window holds them
    assert a.final == pytest.approx(0.8) and b.final == pytest.approx(1.0)
    assert a.at(None) == a.final == a.at(400) and a.at(0) == 0.0  # the profile's "value at steps"
    # a known shorter episode (rm_benchmark.py --shortest) divides both; a longer one is ignored
    assert report.renormalize_best({"a": [a], "b": [b]}, {1: 40}) == {1: pytest.approx(1 / 40)}
    assert a.final == pytest.approx(0.4) and b.final == pytest.approx(0.5)
    assert report.renormalize_best({"a": [a], "b": [b]}, {1: 90, 2: 30}) == {1: pytest.approx(1 / 80), 2: 1 / 30}
    assert a.final == pytest.approx(0.8)
    with pytest.raises(ValueError, match="map 1: a shortest episode of 0"):
        report.renormalize_best({"a": [a]}, {1: 0})
    assert report.summarize("b", [b]).finals_by_map(400) == [[pytest.approx(1.0)]]

    script = ["scripts/rm_benchmark.py", "--compare", str(cmp), "--suite", "office-single"]
    out = subprocess.run([sys.executable, *script], capture_output=True, text=True, check=True).stdout
    assert "| A | 4 |" in out and "| B | 2 |" in out and "published CRM" in out
    two = ["scripts/rm_benchmark.py", str(tmp_path / "one"), "--label", "X", "--runs", "Y", str(tmp_path / "one")]
    out = subprocess.run([sys.executable, *two, "--suite", "office-single"], capture_output=True, text=True).stdout
    assert "| X | 1 |" in out and "| Y | 1 |" in out  # --runs: a second learner from run directories
    lone = subprocess.run([sys.executable, *two[:-1], "--suite", "office-single"], capture_output=True, text=True)
    assert lone.returncode == 2 and lone.stderr.count("\n") == 1 and "--runs Y" in lone.stderr
    bad = subprocess.run(
        [sys.executable, "scripts/rm_benchmark.py", str(tmp_path), "--suite", "office-single"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no benchmark metric" in bad.stderr
    zero = subprocess.run(
        [sys.executable, *two, "--suite", "office-single", "--xmax", "0"], capture_output=True, text=True
    )
    assert zero.returncode == 2 and zero.stderr.count("\n") == 1 and "--xmax 0" in zero.stderr and not zero.stdout
    for extra, fragment in ((["--xmax", "100"], "give --figure"), (["--profile-at", "100"], "give --profile")):
        alone = subprocess.run(
            [sys.executable, *two, "--suite", "office-single", *extra], capture_output=True, text=True
        )
        assert alone.returncode == 2 and alone.stderr.count("\n") == 1 and fragment in alone.stderr and not alone.stdout


def test_the_craft_dqn_benchmark_config_runs_and_reports_the_metric(tmp_path):
    """A tiny budget of ``configs/benchmarks/craft_t10_dqn.yaml`` (deep autoreset,
    planning on the learned network): the metric divides by the exact optimum of map 1
    and the budget counts the copies."""
    import json

    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.episodes=2", "train.steps_per_episode=30", "dqn.n_envs=4", "dqn.learning_starts=64"]
    over += ["dqn.batch_size=32", "agent.planning_sweeps=2", "safety.refresh_interval=10"]
    train(load_config("configs/benchmarks/craft_t10_dqn.yaml", over), tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["normalized_setting"]["total_steps"] == 2 * 30 * 4
    assert summary["normalized_optimal"] == pytest.approx(0.016092, abs=5e-6)  # docs/reward_machines.md, M1
    assert len(summary["normalized_reward"]) == 1


@pytest.mark.parametrize(
    "suite, maps, runs",
    [("office", {1}, 60), ("craft", set(range(1, 11)), 6), ("water", {1, 2, 3}, 2), ("water_falloff", {1, 2, 3}, 3)],
)
def test_the_benchmark_comparison_specs_validate_and_name_their_maps(suite, maps, runs):
    """``configs/benchmarks/<suite>_compare.yaml``: every variant's config is valid, the
    variants are named ``"<learner> / M<map>"`` with the map they set (the report pools
    by that name), the runs per variant are the published ones (three seeds for the Water
    fall-off reading, our measured pool), and the Water spec's
    "recommended" variants are the learner of ``water_t10_falloff.yaml``."""
    import yaml

    from deepqsq.compare.spec import load_spec

    spec = load_spec(f"configs/benchmarks/{suite}_compare.yaml")
    tasks = spec.tasks()
    recommended = False
    assert spec.runs == runs and len(tasks) == runs * len(spec.variants)
    seen = set()
    for task in tasks:
        config = yaml.safe_load(task.config_yaml)
        m = (config["env"].get("kwargs") or {}).get("map", 1)
        if " / M" in task.variant:
            assert task.variant.endswith(f" / M{m}")
        seen.add(m)
        if task.variant.startswith("recommended / "):  # the learner of water_t10_falloff.yaml, key by key
            from dataclasses import replace

            from deepqsq.config import from_dict, load_config

            assert suite == "water_falloff"
            want = load_config("configs/benchmarks/water_t10_falloff.yaml", [f"env.kwargs.map={m}"])
            assert from_dict(config) == replace(want, train=replace(want.train, seed=config["train"]["seed"]))
            recommended = True
    assert seen == maps and recommended == (suite == "water_falloff")


def test_the_report_cuts_a_longer_run_to_the_run_a_smaller_budget_makes(tmp_path):
    """``report.truncate`` (``rm_benchmark.py --budget``): the first blocks of a 4-block
    run, redrawn at a 2-block budget, equal the 2-block run of the same seed: same
    episodes, same curve; a larger budget or a partial block is refused."""
    from deepqsq.benchmarks import report
    from deepqsq.config import load_config
    from deepqsq.training.run import train

    over = ["train.runs=2", "train.steps_per_episode=500"]
    for blocks in (2, 4):
        train(
            load_config("configs/benchmarks/office_t3.yaml", [*over, f"train.episodes={blocks}"]),
            tmp_path / f"b{blocks}",
            progress=False,
        )
    load_runs = _rm_benchmark().load_runs
    short, long = load_runs(tmp_path / "b2"), load_runs(tmp_path / "b4")
    assert long[0].setting.total_steps == 2_000 and len(long[0].lengths) > len(short[0].lengths)
    groups = {"long": long}
    report.truncate(groups, 1_000)
    for a, b in zip(short, long, strict=True):
        assert b.lengths == a.lengths and b.rewards == a.rewards and b.setting == a.setting
        assert b.curve == pytest.approx(a.curve)
    with pytest.raises(ValueError, match="not 3,000"):
        report.truncate({"x": load_runs(tmp_path / "b4")}, 3_000)
    with pytest.raises(ValueError, match="whole number"):
        report.truncate({"x": load_runs(tmp_path / "b4")}, 1_250)


def test_the_tail_column_reads_the_runs_budget_not_their_last_common_tick(tmp_path):
    from deepqsq.benchmarks import report

    setting = Setting(window=1, total_steps=10_000, ticks=10)
    full = report.RunLog(tmp_path, 0, 1, setting, [0.5] * 9 + [0.9])
    short = report.RunLog(tmp_path, 1, 1, setting, [0.5] * 9 + [None])  # missed the last tick
    res = report.summarize("x", [full, short])
    assert res.rows[-1][0] == 9.0  # the last tick both filled
    row = report.table([res], {}).splitlines()[2].split("|")
    assert row[6].strip() == ""  # (9,000, 10,000] holds no common tick; not the 9,000 one
    assert report.table([report.summarize("y", [full])], {}).splitlines()[2].split("|")[6].strip() == "0.900"


def test_the_figure_tells_every_learner_apart_from_the_others_and_the_published(tmp_path):
    """:func:`deepqsq.benchmarks.report.plot_curves`: up to 24 learners of ours get distinct
    colour and line-style pairs, none in the colours of the published curves (matplotlib's
    first four), and the figure is written."""
    import matplotlib.colors as mcolors

    from deepqsq.benchmarks import report

    styles = [report.our_style(i) for i in range(24)]
    assert len(set(styles)) == 24
    published = {mcolors.to_hex(f"C{k}") for k in range(4)}
    assert not {mcolors.to_hex(c) for c, _ in styles} & published
    setting = Setting(2, 400, 4)
    run = report.RunLog(tmp_path, 0, 1, setting, [0.5, 1.0, 1.0, 1.0], [80] * 5, [1.0] * 5)
    results = [report.summarize(f"L{i}", [run]) for i in range(10)]
    report.plot_curves(results, {}, tmp_path / "f.png", "t")
    assert (tmp_path / "f.png").stat().st_size > 0
    assert report.plot_curves(results, {}, tmp_path / "g.png", "t", xmax=300) == (0, 300)


def test_the_report_reads_runs_on_another_grid_of_ticks_and_at_given_steps(tmp_path):
    """``report.retick`` (``rm_benchmark.py --tick-steps``) redraws a run on a coarser grid
    from its episode log, by hand; ``report.at_table`` (``--at``) gives the median and
    each run's value at the last tick at or before the steps; the script refuses a grid
    that does not divide the budget and bad ``--at`` steps with one line, exit 2."""
    import subprocess
    import sys

    from deepqsq.benchmarks import report
    from deepqsq.config import load_config
    from deepqsq.training.run import train

    # episodes end at 50, 150, 250, 350 env steps; completions in 100 steps over a best of 80
    run = report.RunLog(tmp_path, 0, 1, Setting(2, 400, 4), [], [50, 100, 100, 100], [0.0, 1.0, 1.0, 1.0], 1 / 80)
    report.retick({"a": [run]}, 100)
    # the tick at 100 holds the first (failed) episode; at 200 (0 + 0.8) / 2; at 300 both
    # completions; the episode that would fill the last tick is past the budget's end
    assert run.curve == [0.0, pytest.approx(0.4), pytest.approx(0.8), None]
    report.retick({"a": [run]}, 200)
    assert run.setting == Setting(2, 400, 2) and run.curve == [pytest.approx(0.4), None]
    with pytest.raises(ValueError, match="whole number of 300-step ticks"):
        report.retick({"a": [run]}, 300)
    with pytest.raises(ValueError, match="positive"):
        report.retick({"a": [run]}, 0)
    report.retick({"a": [run]}, 100)
    crm = [(0.1, 0.0, 0.5, 0.0), (0.3, 0.0, 0.7, 0.0)]
    text = report.at_table([report.summarize("a", [run])], {"crm": crm}, [150, 300]).splitlines()
    assert text[2] == "| a | 1 | 0.000 | 0.800 |" and text[3] == "| published CRM | | 0.500 | 0.700 |"
    assert text[-1] == f"| a: {tmp_path.name} | 1 | 0.000 | 0.800 |"
    # a tick in thousands of steps is a float (261.6 * 1000 > 261,600): still "at or before"
    assert report.median_at([(261.6, 0.0, 0.5, 0.0)], 261_600) == 0.5
    assert report.median_at([(261.6, 0.0, 0.5, 0.0)], 261_599) is None
    early = report.at_table([report.summarize("a", [run])], {}, [50]).splitlines()
    assert early[2] == "| a | 1 |  |" and early[-1].endswith("| 1 | 0.000 |")  # no tick yet; 0 for the run

    over = ["train.runs=1", "train.steps_per_episode=500"]
    for blocks in (1, 2):
        config = load_config("configs/benchmarks/office_t3.yaml", [*over, f"train.episodes={blocks}"])
        train(config, tmp_path / f"b{blocks}", progress=False)
    base = [sys.executable, "scripts/rm_benchmark.py", str(tmp_path / "b2"), "--suite", "office-single"]
    out = subprocess.run([*base, "--tick-steps", "100", "--at", "500,1000"], capture_output=True, text=True)
    assert out.returncode == 0 and "| median at env steps | runs | 500 | 1,000 |" in out.stdout
    assert out.stdout.count("| ours: b2 | 1 |") == 1  # one row per run, at both steps
    # --shortest joins the Water normaliser (the Office run read as a Water one: map 1)
    water = [sys.executable, "scripts/rm_benchmark.py", str(tmp_path / "b2"), "--suite", "water-single"]
    out = subprocess.run([*water, "--shortest", "1:5"], capture_output=True, text=True)
    assert out.returncode == 0 and "{1: 0.2}" in out.stdout
    refusals = [
        (base, ["--tick-steps", "300"], "300-step ticks"),
        (base, ["--tick-steps", "0"], "positive"),
        (base, ["--at", "1000,x"], "--at 1000,x"),
        (base, ["--at", "0"], "--at 0"),
        (base, ["--shortest", "1:38"], "for water-single"),
        (water, ["--shortest", "1:38,1:40"], "map 1 is given twice"),
        (water, ["--shortest", "x:3"], "MAP:STEPS"),
        (water, ["--shortest", "1:0"], "positive"),
        (water[:3] + [str(tmp_path / "b1")] + water[3:], [], "different budgets"),  # after the normaliser
    ]
    for script, extra, fragment in refusals:
        bad = subprocess.run([*script, *extra], capture_output=True, text=True)
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and fragment in bad.stderr and not bad.stdout
