"""Plots of a comparison, one colour per variant, bands over runs.

* ``learning_curves.png``: return per episode against env steps (mean, min-max band);
* ``unsafe_visits.png``: unsafe visits during training, running total against env steps;
* ``satisfaction.png``: from the runs' ``evaluations.csv`` (``train.eval_every``):
  exact satisfaction and expected rounds of the policy the agent acts with (argmax
  Q + β·Q_s with safety values, argmax Q without), or the Monte Carlo P(round before
  violation) and mean rounds without an exact model;
* ``wall_time.png``: training wall time per variant (mean and the runs).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from deepqsq.training.plots import _plt, _save, finish_satisfaction


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _num(x: str) -> float:
    return float(x) if x not in ("", None) else math.nan


def _episode_series(runs: list[Path], key: str, cumulative: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """``(x, Y)``: mean cumulative env steps per episode and ``(runs, episodes)`` values."""
    series, steps = [], []
    for d in runs:
        rows = _read_csv(d / "metrics.csv")
        y = np.array([_num(r[key]) for r in rows])
        s = np.cumsum([_num(r["env_steps"]) for r in rows])
        series.append(np.cumsum(y) if cumulative else y)
        steps.append(s)
    if not series:
        return None
    n = min(len(s) for s in series)
    return np.mean([s[:n] for s in steps], axis=0), np.array([s[:n] for s in series])


def _band(ax, x, ys, i, label) -> None:
    ax.plot(x, ys.mean(0), color=f"C{i}", label=f"{label} ({len(ys)} runs)")
    if len(ys) > 1:
        ax.fill_between(x, ys.min(0), ys.max(0), color=f"C{i}", alpha=0.18, lw=0)


def write_plots(runs: dict[str, list[Path]], summaries: dict[str, list[dict]], out: Path) -> list[str]:
    """Draw the plots into ``out``; returns the file names written."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, key, cumulative, ylabel in (
        ("learning_curves.png", "return", False, "return per episode"),
        ("unsafe_visits.png", "unsafe_visits", True, "unsafe visits, running total"),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 3.8))
        for i, (variant, dirs) in enumerate(runs.items()):
            s = _episode_series(dirs, key, cumulative)
            if s is not None:
                _band(ax, s[0], s[1], i, variant)
        ax.set_xlabel("env steps per run")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        _save(fig, out / name)
        written.append(name)
    if _satisfaction(runs, out / "satisfaction.png"):
        written.append("satisfaction.png")
    fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(summaries) + 2), 3.6))
    names = list(summaries)
    for i, v in enumerate(names):
        t = [s["wall_time_s"] for s in summaries[v]]
        ax.bar(i, np.mean(t) if t else 0.0, color=f"C{i}", alpha=0.6)
        ax.plot([i] * len(t), t, "k.", ms=4)
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("training wall time per run, s")
    _save(fig, out / "wall_time.png")
    written.append("wall_time.png")
    return written


def _satisfaction(runs: dict[str, list[Path]], path: Path) -> bool:
    plt = _plt()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
    drawn = False
    refs = {}
    for i, (variant, dirs) in enumerate(runs.items()):
        tables = [_read_csv(d / "evaluations.csv") for d in dirs if (d / "evaluations.csv").exists()]
        if not tables:
            continue
        exact = tables[0][0]["method"] == "exact"
        if exact:
            pick, plain = ("safe_satisfaction", "safe_expected_rounds"), ("satisfaction", "expected_rounds")
        else:
            pick = ("mc_safe_p_round_before_violation", "mc_safe_mean_rounds")
            plain = ("mc_p_round_before_violation", "mc_mean_rounds")
        if all(math.isnan(_num(r[pick[0]])) for r in tables[0]):
            pick = plain
        n = min(len(t) for t in tables)
        x = np.mean([[_num(r["env_steps"]) for r in t[:n]] for t in tables], axis=0)
        for ax, key in zip((left, right), pick, strict=True):
            _band(ax, x, np.array([[_num(r[key]) for r in t[:n]] for t in tables]), i, variant)
        if exact:
            refs = {"pmax": _num(tables[0][0]["pmax"]), "best": _num(tables[0][0]["max_expected_rounds"])}
        drawn = True
    if not drawn:
        _plt().close(fig)
        return False
    pair = (refs["pmax"], refs["best"]) if refs else None
    finish_satisfaction(fig, left, right, path, pair, "mean rounds per episode, Monte Carlo")
    return True
