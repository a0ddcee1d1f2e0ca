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
With ``--figure PNG`` it also draws each variant's periodic evaluations over env steps
(the median over all runs of all directories, and the band from the lowest to the
highest run).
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


def _curve(run: Path, best: float) -> tuple[list[int], list[float]]:
    with open(run / "evaluations.csv") as f:
        rows = list(csv.DictReader(f))
    return [int(r["env_steps"]) for r in rows], [float(r["safe_expected_rounds"]) / best for r in rows]


def figure(curves: dict[str, list[tuple[list[int], list[float]]]], path: Path, title: str) -> None:
    """Median and min-max band per variant of the runs' evaluation curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (name, runs) in enumerate(curves.items()):
        n = min(len(x) for x, _ in runs)
        steps = np.array(runs[0][0][:n])
        ys = np.array([y[:n] for _, y in runs])
        ax.plot(steps, np.median(ys, axis=0), color=f"C{i}", label=f"{name} ({len(runs)} runs)")
        ax.fill_between(steps, ys.min(axis=0), ys.max(axis=0), color=f"C{i}", alpha=0.2)
    ax.axhline(1.0, color="k", ls=":", lw=1, label="best possible")
    ax.set_xlabel("env steps per run")
    ax.set_ylabel("exact E[rounds] / best (safe greedy policy)")
    ax.set_ylim(-0.02, 1.05)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="comparison directories (one per layout)")
    ap.add_argument("--fraction", type=float, default=0.8, help="the share of the best for time-to-target")
    ap.add_argument("--figure", type=Path, help="also draw the evaluation curves into this PNG")
    ap.add_argument("--title", default="", help="the figure's title")
    args = ap.parse_args()
    rows: dict[str, dict[str, list]] = {}
    curves: dict[str, list] = {}
    for directory in args.dirs:
        for name, runs in _runs(directory).items():
            r = rows.setdefault(name, {"frac": [], "unsafe": [], "time": [], "steps_to": [], "time_to": []})
            for run in runs:
                s = json.loads((run / "summary.json").read_text())
                r["frac"].append(s["safe_horizon_metrics"][0]["expected_rounds"] / s["max_expected_rounds"])
                r["unsafe"].append(s["unsafe_visits"][0])
                r["time"].append(s["wall_time_s"])
                curves.setdefault(name, []).append(_curve(run, s["max_expected_rounds"]))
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

    if args.figure:
        figure({k: v for k, v in curves.items() if v}, args.figure, args.title)


if __name__ == "__main__":
    main()
