"""Our Reward Machines benchmark runs against the published curves: a table and a figure.

Train first (one run directory per map, each with ``benchmark.metric: rm``), then:

    python scripts/rm_benchmark.py runs/bench-office --published deepqsq/benchmarks/published \\
        --suite office-single --figure docs/figures/rm_office.png
    python scripts/rm_benchmark.py runs/bench-craft-m{1..10} --suite craft-single --figure docs/figures/rm_craft.png

It pools every run of every directory (maps x seeds), prints the steps at which the
median over them first reaches 0.9 and 0.95 of the optimum, the final 25th / 50th / 75th
percentiles, the interquartile mean with a 95% stratified bootstrap interval (rliable,
``pip install "deepqsq[bench]"``; strata: the directories) at the end, and the same
thresholds of the published curves found in ``--published`` (``<suite>-<agent>.txt``);
with ``--figure`` it draws our median and 25-75% band over the published medians and
bands on the same axes.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from deepqsq.benchmarks.rm_metric import Setting, first_reaching, iqm_interval, percentiles, read_summary

AGENTS = ("ql", "ql-rs", "hrm", "crm")


def load(directory: Path) -> tuple[Setting, list[list[float | None]]]:
    """A run directory's setting and one curve per run (tick values, None where unfilled)."""
    summary = json.loads((directory / "summary.json").read_text())
    s = summary["normalized_setting"]
    setting = Setting(s["window"], s["total_steps"], s["ticks"])
    tick = setting.total_steps / setting.ticks
    curves: dict[int, list[float | None]] = {}
    with open(directory / "normalized.csv") as f:
        for row in csv.DictReader(f):
            run = int(row["run"])
            curves.setdefault(run, [None] * setting.ticks)[int(round(int(row["env_steps"]) / tick)) - 1] = float(
                row["normalized_reward"]
            )
    return setting, [curves.get(r, [None] * setting.ticks) for r in range(len(summary["normalized_reward"]))]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path)
    p.add_argument("--suite", required=True, help="office-single, craft-single or water-single")
    p.add_argument("--published", type=Path, help="folder with the published <suite>-<agent>.txt files")
    p.add_argument("--figure", type=Path)
    p.add_argument("--title", default="")
    args = p.parse_args()
    loaded = [load(d) for d in args.dirs]
    setting = loaded[0][0]
    if any(s != setting for s, _ in loaded):
        raise SystemExit("rm_benchmark: the directories were trained with different budgets or windows")
    curves = [c for _, cs in loaded for c in cs]
    rows = percentiles(curves, setting)
    finals = [[next(v for v in reversed(c) if v is not None) for c in cs] for _, cs in loaded]
    print(f"ours: {len(curves)} runs in {len(loaded)} directories")
    print("| curve | median reaches 0.9 | median reaches 0.95 | final p25 / median / p75 |")
    print("|---|---|---|---|")
    last = rows[-1]
    print(
        f"| ours | {first_reaching(rows, 0.9)} | {first_reaching(rows, 0.95)} | "
        f"{last[1]:.3f} / {last[2]:.3f} / {last[3]:.3f} |"
    )
    published = {}
    if args.published:
        for agent in AGENTS:
            path = args.published / f"{args.suite}-{agent}.txt"
            if path.exists():
                published[agent] = read_summary(path.read_text())
                pr = published[agent]
                print(
                    f"| published {agent} | {first_reaching(pr, 0.9)} | {first_reaching(pr, 0.95)} | "
                    f"{pr[-1][1]:.3f} / {pr[-1][2]:.3f} / {pr[-1][3]:.3f} |"
                )
    iqm = iqm_interval(finals)
    if iqm is not None:
        print(f"final interquartile mean {iqm[0]:.3f}, 95% stratified bootstrap interval [{iqm[1]:.3f}, {iqm[2]:.3f}]")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for agent, pr in published.items():
            x = [r[0] * 1000 for r in pr]
            ax.plot(x, [r[2] for r in pr], lw=1.2, label=f"published {agent.upper()}")
            ax.fill_between(x, [r[1] for r in pr], [r[3] for r in pr], alpha=0.12)
        x = [r[0] * 1000 for r in rows]
        ax.plot(x, [r[2] for r in rows], color="black", lw=2, label="deepqsq (median)")
        ax.fill_between(x, [r[1] for r in rows], [r[3] for r in rows], color="black", alpha=0.2, label="25-75%")
        ax.set_xlabel("env steps")
        ax.set_ylabel("reward per step / optimal")
        ax.set_ylim(0, 1.1)
        ax.set_title(args.title or args.suite)
        ax.legend(fontsize=8, loc="lower right")
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=120)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
