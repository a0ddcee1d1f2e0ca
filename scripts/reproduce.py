"""Reproduce the paper's Examples 1 and 2 with the paper's budgets and print the tables
of docs/reproduction.md.

Run: python scripts/reproduce.py [--out runs/reproduction] [--figures docs/figures]

Every config of ``configs/paper/`` is trained with its budget; Example 1 is also run
with 50 seeds (``--set train.runs=50``) to show the spread behind 5-run means. The
figures of the first run of each config are copied to ``--figures``.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

from deepqsq.config import load_config
from deepqsq.training.run import prepare, train
from deepqsq.training.trainer import column

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = [
    "example1_det_q",
    "example1_det_safe",
    "example1_det_qsq",
    "example1_stoch_q",
    "example1_stoch_safe",
    "example1_stoch_qsq",
    "example1_stoch_safe_tuned",
    "example2_q",
    "example2_safe",
    "example2_qsq",
]
EXPLORATION = {
    "ε-greedy (ε = 1/episode)": ["explore.kind=egreedy", "explore.schedule=inverse", "explore.start=1.0"],
    "Boltzmann (T = 0.1 → 0.001, exponential)": [
        "explore.kind=boltzmann",
        "explore.schedule=exponential",
        "explore.start=0.1",
        "explore.end=0.001",
    ],
    "quantum (p = 0.1 → 0.01, linear)": [
        "explore.kind=quantum",
        "explore.schedule=linear",
        "explore.start=0.1",
        "explore.end=0.01",
    ],
}


def run(name: str, out: Path, overrides: list[str]) -> tuple[dict, Path]:
    config = load_config(ROOT / "configs" / "paper" / f"{name}.yaml", overrides)
    target = out / (name + ("-" + "-".join(o.replace("=", "") for o in overrides) if overrides else ""))
    if target.exists():
        shutil.rmtree(target)
    t0 = time.perf_counter()
    summary = train(prepare(config), target, progress=False)
    summary["_seconds"] = time.perf_counter() - t0
    return summary, target


FIGURES = {
    "example1_det_safe": ("value_maps", "safety_maps", "unsafe_visits"),
    "example1_det_q": ("unsafe_visits",),
    "example1_stoch_q": ("unsafe_visits", "value_maps"),
    "example1_stoch_safe": ("unsafe_visits", "value_maps", "safety_maps"),
    "example1_stoch_safe_tuned": ("value_maps",),
    "example2_q": ("unsafe_visits", "trajectories"),
    "example2_safe": ("unsafe_visits", "trajectories"),
    "example2_qsq": ("unsafe_visits", "trajectories"),
    "example1_det_qsq": ("unsafe_visits",),
}


def fmt_range(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():,.1f} ({v.min():,.0f}–{v.max():,.0f})"


def fmt_prob(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3f} ({v.min():.3f}–{v.max():.3f})"


def window_reduction(q_dir: Path, safe_dir: Path, window: int) -> list[float]:
    """Per window of episodes: 1 - (unsafe visits with safety) / (without)."""
    from deepqsq.training.trainer import METRIC_COLUMNS

    def per_episode(d: Path) -> np.ndarray:
        rows = [line.split(",") for line in (d / "metrics.csv").read_text().splitlines()[1:]]
        rows = [[float(x) for x in r] for r in rows]
        ep = column(rows, "episode").astype(int)
        un = column(rows, "unsafe_visits")
        total = np.zeros(ep.max())
        np.add.at(total, ep - 1, un)
        assert METRIC_COLUMNS[0] == "run"
        return total

    q, s = per_episode(q_dir), per_episode(safe_dir)
    n = len(q) // window
    return [
        1 - s[i * window : (i + 1) * window].sum() / max(q[i * window : (i + 1) * window].sum(), 1) for i in range(n)
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/reproduction")
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    ap.add_argument("--only", choices=("paper", "exploration", "seeds"), help="run one part only")
    args = ap.parse_args()
    out = Path(args.out)
    figures = Path(args.figures)
    figures.mkdir(parents=True, exist_ok=True)
    if args.only in (None, "paper"):
        paper(out, figures)
    if args.only in (None, "exploration"):
        exploration(out)
    if args.only in (None, "seeds"):
        seeds(out)


def exploration(out: Path) -> None:
    """The exploration rules at equal budgets (paper budgets, safety values on)."""
    columns = ["grid", "exploration", "unsafe visits: mean (min–max)", "greedy policy: satisfaction or P(no violation)"]
    print("\n| " + " | ".join(columns) + " |")
    print("|---|---|---|---|")
    for base in ("example1_det_safe", "example1_stoch_safe", "example2_safe"):
        for label, sets in EXPLORATION.items():
            s, _ = run(base, out, [*sets, "train.plots=false"])
            if s["pmax_is_zero"]:
                metric = f"P(no violation within {s['steps_per_episode']}) " + fmt_prob(
                    [m["p_no_violation"] for m in s["horizon_metrics"]]
                )
            else:
                metric = f"{fmt_prob(s['policy_satisfaction'])} (Pmax {s['pmax']:.4f})"
            print(f"| {base.replace('_safe', '')} | {label} | {fmt_range(s['unsafe_visits'])} | {metric} |")


def paper(out: Path, figures: Path) -> None:
    """Every paper config with its budget; the summary table and the figures."""
    results = {}
    for name in CONFIGS:
        summary, target = run(name, out, [])
        results[name] = (summary, target)
        for fig in FIGURES.get(name, ()):
            shutil.copy(target / "plots" / f"{fig}.png", figures / f"{name}_{fig}.png")
    header = ["config", "runs", "unsafe visits: mean (min–max)", "violation episodes", "greedy policy satisfaction"]
    print("| " + " | ".join([*header, "Pmax", "value error", "time s"]) + " |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (s, _) in results.items():
        sat = fmt_prob(s["policy_satisfaction"])
        print(
            f"| {name} | {s['runs']} | {fmt_range(s['unsafe_visits'])} | {fmt_range(s['violation_episodes'])} "
            f"| {sat} | {s['pmax']:.4f} | {s['value_error_max']:.3f} | {s['_seconds']:.1f} |"
        )
    print()
    for name in ("example2_q", "example2_safe", "example2_qsq"):
        s = results[name][0]
        h = s["horizon_metrics_mean"]
        print(
            f"{name}: Table 1 unsafe visits min {min(s['unsafe_visits']):,} max {max(s['unsafe_visits']):,}; "
            f"H={h['horizon']}: P(no violation) {h['p_no_violation']:.4f}, E[rounds] {h['expected_rounds']:.2f}, "
            f"P(round before violation) {h['p_round_before_violation']:.4f}; "
            f"per run P(no violation) {[round(m['p_no_violation'], 3) for m in s['horizon_metrics']]}"
        )
    red = window_reduction(results["example1_stoch_q"][1], results["example1_stoch_safe"][1], 1000)
    saved = [round(float(x), 2) for x in red]
    print(f"\nExample 1 stochastic, unsafe visits saved by safety values per 1,000 episodes: {saved}")
    from deepqsq.quantum.plots import backends, noise_levels

    noise_levels(figures / "quantum_noise_levels.png")
    backends(figures / "quantum_backends.png")


def seeds(out: Path) -> None:
    """Example 1 with 50 seeds."""
    print("\n50 seeds:")
    for name in ("example1_det_q", "example1_det_safe", "example1_stoch_q", "example1_stoch_safe"):
        s, _ = run(name, out, ["train.runs=50", "train.plots=false"])
        sats = np.array(s["policy_satisfaction"])
        print(
            f"| {name} | 50 | {fmt_range(s['unsafe_visits'])} | median {np.median(s['unsafe_visits']):,.0f} "
            f"| optimal in {int((sats >= s['pmax'] - 1e-9).sum())}/50, mean {sats.mean():.3f} | {s['_seconds']:.1f} |"
        )


if __name__ == "__main__":
    main()
