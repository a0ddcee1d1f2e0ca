"""Our Reward Machines benchmark runs against the published curves: a table and figures.

Train first (run directories with ``benchmark.metric: rm``, or a comparison of a spec in
``configs/benchmarks/``), then for example:

    python scripts/rm_benchmark.py runs/bench-office --suite office-single \\
        --figure docs/figures/rm_office.png
    python scripts/rm_benchmark.py runs/bench-craft-m{1..10} --suite craft-single --figure docs/figures/rm_craft.png
    python scripts/rm_benchmark.py --compare runs/water --suite water-single \\
        --figure docs/figures/rm_water.png --profile docs/figures/rm_water_profile.png

Positional directories are pooled as one learner (``--label``, default ``ours``);
``--runs LABEL DIR...`` (repeatable) adds another learner from its run directories; a
comparison directory (``--compare``, repeatable) adds one learner per variant name
before `` / M<map>``. It prints, per learner and for the published agents found in
``--published``, where the median over runs first reaches 0.9 and 0.95, the final
percentiles and the interquartile mean with a 95% stratified bootstrap interval
(rliable, ``pip install "deepqsq[bench]"``); ``--figure`` draws the medians and 25-75%
bands over the published ones, ``--profile`` the performance profiles. ``--tick-steps``
reads every run on another grid of ticks (``10000``: the published Water summaries'
grid, where a 480,000-step run's own is every 2,400 steps); ``--at 200000,430000``
adds the medians and every run's value at those env steps. ``--shortest 1:38,2:36``
(Water) divides each map by the best of those episode lengths and its runs' own, so that
reports on different sets of runs share one normaliser. Water curves are
divided by the best episode of each map over every run given (the published export's
normaliser). The directories are read here (:func:`load_runs`, :func:`load_comparison`);
the pooling, tables and figures are :mod:`deepqsq.benchmarks.report`.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import yaml

from deepqsq.benchmarks import report
from deepqsq.benchmarks.report import RunLog
from deepqsq.benchmarks.rm_metric import Setting
from deepqsq.compare.spec import Variant

PUBLISHED = Path(__file__).resolve().parents[1] / "deepqsq" / "benchmarks" / "published"


def load_runs(directory: str | Path) -> list[RunLog]:
    """Every run of one run directory (``benchmark.metric: rm``).

    Raises:
        ValueError: When the directory holds no benchmark metric.

    """
    d = Path(directory)
    try:
        summary = json.loads((d / "summary.json").read_text())
        s = summary["normalized_setting"]
    except (OSError, ValueError, KeyError):
        raise ValueError(f"{d}: no benchmark metric (train with benchmark.metric: rm)") from None
    setting = Setting(s["window"], s["total_steps"], s["ticks"])
    config = yaml.safe_load((d / "config.yaml").read_text())
    kwargs = config.get("env", {}).get("kwargs") or {}
    env_map = int(kwargs.get("map", 1 if "Office" in str(config.get("env", {}).get("id", "")) else 0))
    n = len(summary["normalized_reward"])
    tick = setting.total_steps / setting.ticks
    curves: list[list[float | None]] = [[None] * setting.ticks for _ in range(n)]
    with open(d / "normalized.csv") as f:
        for row in csv.DictReader(f):
            curves[int(row["run"])][int(round(int(row["env_steps"]) / tick)) - 1] = float(row["normalized_reward"])
    optimal = summary.get("normalized_optimal", 1.0)
    block_steps = setting.total_steps // max(1, int(summary.get("episodes", 1)))
    runs = [RunLog(d, r, env_map, setting, curves[r], optimal=optimal, block_steps=block_steps) for r in range(n)]
    if (d / "episodes.csv").exists():
        with open(d / "episodes.csv") as f:
            rows = sorted(csv.DictReader(f), key=lambda e: (int(e["run"]), int(e["index"])))
        for e in rows:
            log = runs[int(e["run"])]
            log.lengths.append(int(e["env_steps"]))
            log.blocks.append(int(e["block"]))
            log.rewards.append(1.0 if e["outcome"] == "done" else 0.0)
    return runs


def load_comparison(out: str | Path) -> dict[str, list[RunLog]]:
    """The runs of a ``deepqsq compare`` directory, by learner: a variant named
    ``"<learner> / M<map>"`` joins ``<learner>``'s runs (any other name is a learner
    of its own).
    """
    out = Path(out)
    spec = yaml.safe_load((out / "spec.yaml").read_text())
    groups: dict[str, list[RunLog]] = {}
    for v in spec["variants"]:
        name = str(v["name"])
        learner = name.rsplit(" / ", 1)[0] if " / M" in name else name
        variant_dir = out / "runs" / Variant(name, ()).slug
        for run_dir in sorted(variant_dir.glob("run-*")):
            if (run_dir / "summary.json").exists():
                groups.setdefault(learner, []).extend(load_runs(run_dir))
    return groups


def _steps_list(text: str) -> list[int]:
    """``"200000,430000"`` as env steps; a ValueError naming ``--at`` otherwise."""
    try:
        steps = [int(x) for x in text.split(",")]
    except ValueError:
        steps = []
    if not steps or any(s <= 0 for s in steps):
        raise ValueError(f"--at {text}: give comma-separated positive env steps, e.g. 200000,430000")
    return steps


def _shortest(text: str) -> dict[int, int]:
    """``"1:38,2:36"`` as ``{map: env steps}``; a ValueError naming ``--shortest`` otherwise."""
    out = {}
    for item in text.split(","):
        m, _, steps = item.partition(":")
        try:
            key, value = int(m), int(steps)
        except ValueError:
            raise ValueError(f"--shortest {text}: give MAP:STEPS pairs, e.g. 1:38,2:36") from None
        if key in out:
            raise ValueError(f"--shortest {text}: map {key} is given twice")
        out[key] = value  # a length that is not positive: report.renormalize_best refuses it
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="*", type=Path, help="run directories pooled as one learner")
    p.add_argument("--label", default="ours", help="the name of the positional directories' learner")
    p.add_argument(
        "--runs",
        nargs="+",
        action="append",
        default=[],
        metavar="LABEL DIR",
        help="another learner: its name, then its run directories (repeatable)",
    )
    p.add_argument("--compare", action="append", type=Path, default=[], help="a deepqsq compare directory")
    p.add_argument("--suite", required=True, choices=("office-single", "craft-single", "water-single"))
    p.add_argument("--published", type=Path, default=PUBLISHED, help="folder with <suite>-<agent>.txt")
    p.add_argument("--figure", type=Path)
    p.add_argument("--profile", type=Path)
    p.add_argument("--profile-at", type=int, help="env steps at which to compare the runs (default: the end)")
    p.add_argument("--title", default="")
    p.add_argument("--budget", type=int, help="cut every run at this many env steps (runs trained with larger budgets)")
    p.add_argument("--xmax", type=int, help="the figure's x-axis ends at this many env steps (default: all)")
    p.add_argument(
        "--tick-steps",
        type=int,
        help="read every run at ticks of this many env steps (the published Water summaries: 10000) "
        "instead of its budget's 200",
    )
    p.add_argument(
        "--shortest",
        metavar="MAP:STEPS,...",
        help="Water: known shortest completed episodes by map (e.g. from other runs); each map is divided "
        "by the best of these and its runs' episodes",
    )
    p.add_argument(
        "--at",
        metavar="STEPS",
        help="comma-separated env steps: also print the median of each learner and every run's value there",
    )
    args = p.parse_args()
    try:
        at = _steps_list(args.at) if args.at is not None else []
        shortest = _shortest(args.shortest) if args.shortest is not None else {}
        if shortest and args.suite != "water-single":
            raise ValueError(f"--shortest: {args.suite} divides by its exact optimum; the option is for water-single")
        if args.xmax is not None and args.xmax <= 0:
            raise ValueError(f"--xmax {args.xmax}: give a positive number of env steps")
        if args.xmax is not None and not args.figure:
            raise ValueError("--xmax shapes the figure: give --figure too")
        if args.profile_at is not None and not args.profile:
            raise ValueError("--profile-at picks the steps of the profile: give --profile too")
        groups: dict[str, list] = {}
        if args.dirs:
            groups[args.label] = [r for d in args.dirs for r in load_runs(d)]
        for label, *dirs in args.runs:
            if not dirs:
                raise ValueError(f"--runs {label}: give the learner's name, then its run directories")
            groups.setdefault(label, []).extend(r for d in dirs for r in load_runs(Path(d)))
        for out in args.compare:
            for name, runs in load_comparison(out).items():
                groups.setdefault(name, []).extend(runs)
        if not groups:
            raise ValueError("give run directories or --compare")
        if args.budget:
            report.truncate(groups, args.budget)
        if args.tick_steps is not None:
            report.retick(groups, args.tick_steps)
        best = report.renormalize_best(groups, shortest) if args.suite == "water-single" else None
        results = [report.summarize(name, runs) for name, runs in groups.items()]
    except (OSError, ValueError) as exc:
        print(f"rm_benchmark: {exc}", file=sys.stderr)
        return 2
    if best is not None:
        print("best reward per step by map (1 / shortest completed episode):", best)
    published = report.published_curves(args.published, args.suite)
    print(report.table(results, published))
    if at:
        print()
        print(report.at_table(results, published, at))
    title = args.title or args.suite
    if args.figure:
        report.plot_curves(results, published, args.figure, title, args.xmax)
        print(f"figure: {args.figure}")
    if args.profile:
        if report.plot_profiles(results, args.profile, title, args.profile_at):
            print(f"profile: {args.profile}")
        else:
            print("profile: rliable is not installed (pip install 'deepqsq[bench]')", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
