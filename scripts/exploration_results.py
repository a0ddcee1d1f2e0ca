"""The exploration tables of docs/exploration.md from comparison directories.

Run the comparisons first, one directory per grid size and layout, then this script:

    for seed in 0 1 2; do
      deepqsq compare configs/compare/grid50_exploration.yaml --out runs/ex50-$seed --set env.kwargs.seed=$seed
      deepqsq compare configs/compare/grid100_exploration.yaml --out runs/ex100-$seed --set env.kwargs.seed=$seed
    done
    python scripts/exploration_results.py runs/ex50-0 runs/ex50-1 runs/ex50-2
    python scripts/exploration_results.py runs/ex100-0 runs/ex100-1 runs/ex100-2

It prints a Markdown table, one row per variant: every run's exact E[rounds per episode]
of the safe greedy policy as a fraction of the best (``max_expected_rounds``), unsafe
visits during training and their ratio to the first variant (the ε-greedy + safety-values
baseline) at the same budget, training time per run, and the env steps and wall time
until the run's periodic evaluation (``train.eval_every``) first reached 80% of the best
(wall time scaled from the run's training time by the share of env steps; "-" if never).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import yaml

from deepqsq.compare.spec import Variant


def _runs(directory: Path) -> dict[str, list[Path]]:
    """Each variant's run directories, in the spec's order (the spec copy the
    comparison keeps; its ``base`` is not read)."""
    spec = yaml.safe_load((directory / "spec.yaml").read_text())
    names = [v["name"] for v in spec["variants"]]
    return {n: sorted((directory / "runs" / Variant(n, ()).slug).glob("run-*")) for n in names}


def _time_to(run: Path, summary: dict, fraction: float) -> tuple[int | None, float | None]:
    best = summary["max_expected_rounds"]
    total = summary["env_steps"][0] if isinstance(summary["env_steps"], list) else summary["env_steps"]
    with open(run / "evaluations.csv") as f:
        for row in csv.DictReader(f):
            if float(row["safe_expected_rounds"]) >= fraction * best:
                steps = int(row["env_steps"])
                return steps, summary["wall_time_s"] * steps / total
    return None, None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="comparison directories (one per layout)")
    ap.add_argument("--fraction", type=float, default=0.8, help="the share of the best for time-to-target")
    args = ap.parse_args()
    rows: dict[str, dict[str, list]] = {}
    for directory in args.dirs:
        for name, runs in _runs(directory).items():
            r = rows.setdefault(name, {"frac": [], "unsafe": [], "time": [], "steps_to": [], "time_to": []})
            for run in runs:
                s = json.loads((run / "summary.json").read_text())
                r["frac"].append(s["safe_horizon_metrics"][0]["expected_rounds"] / s["max_expected_rounds"])
                r["unsafe"].append(s["unsafe_visits"][0])
                r["time"].append(s["wall_time_s"])
                steps, t = _time_to(run, s, args.fraction)
                r["steps_to"].append(steps)
                r["time_to"].append(t)
    names = list(rows)
    base_unsafe = sum(rows[names[0]]["unsafe"]) / max(len(rows[names[0]]["unsafe"]), 1)
    pct = int(round(100 * args.fraction))
    print(
        f"| variant | E[rounds] / best, every run (layouts {', '.join(d.name for d in args.dirs)}) | min | "
        f"unsafe visits (mean) | ratio to {names[0]} | training s per run | env steps to {pct}% | s to {pct}% |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        r = rows[name]
        if not r["frac"]:
            continue
        unsafe = sum(r["unsafe"]) / len(r["unsafe"])
        reached = [x for x in r["steps_to"] if x is not None]
        times = [x for x in r["time_to"] if x is not None]
        steps_to = (
            f"{max(reached):,} (slowest)"
            if len(reached) == len(r["steps_to"])
            else f"reached by {len(reached)} of {len(r['steps_to'])} runs"
        )
        time_to = f"{max(times):.1f}" if len(times) == len(r["time_to"]) else "-"
        print(
            f"| {name} | {', '.join(f'{x:.3f}' for x in r['frac'])} | {min(r['frac']):.3f} | {unsafe:,.0f} | "
            f"{unsafe / base_unsafe:.2f} | {sum(r['time']) / len(r['time']):.1f} | {steps_to} | {time_to} |"
        )


if __name__ == "__main__":
    main()
