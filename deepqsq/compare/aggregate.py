"""Aggregates of a comparison: every summary metric per variant over its runs.

Each run's ``summary.json`` is flattened into named numbers (:func:`flatten_summary`):
per-run lists of length one become their element, nested mappings get dotted names
(``safe_horizon_metrics.expected_rounds``, ``monte_carlo.p_no_violation.estimate``);
text, plots, the roll-ups ``X_mean`` / ``X_stats`` of a per-run entry ``X``
(recomputed here) and private keys are dropped. Per variant and metric: ``n``, ``mean``, ``sd`` (sample standard
deviation), ``min``, ``max`` and a 95% confidence interval of the mean from
Student's t (``mean ± t_{0.975, n-1} · sd / sqrt(n)``; empty for one run).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from deepqsq.io import csv_text
from deepqsq.stats import STATS, describe

TIMING = ("wall_time_s", "env_steps_per_s", "evaluation_time_s")
"""Metrics that measure the machine rather than the learner."""
_SKIP = ("plots", "env", "formula", "interrupted", "runs", "episodes_done")


def flatten_summary(summary: dict[str, Any]) -> dict[str, float]:
    """The numeric metrics of one run's summary (see the module docstring)."""
    out: dict[str, float] = {}

    def visit(prefix: str, value: Any) -> None:
        if isinstance(value, bool):
            out[prefix] = float(value)
        elif isinstance(value, (int, float)):
            out[prefix] = float(value)
        elif isinstance(value, list) and len(value) == 1:
            visit(prefix, value[0])
        elif isinstance(value, dict):
            for k, v in value.items():
                visit(f"{prefix}.{k}", v)

    for key, value in summary.items():
        rollup = key.endswith(("_mean", "_stats")) and key.rsplit("_", 1)[0] in summary
        if key.startswith("_") or key in _SKIP or rollup:
            continue
        visit(key, value)
    return out


def aggregate(per_variant: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, dict[str, float]]]:
    """``{variant: {metric: describe(values over runs)}}`` from each run's summary."""
    out = {}
    for variant, summaries in per_variant.items():
        flat = [flatten_summary(s) for s in summaries]
        metrics = sorted({k for f in flat for k in f})
        out[variant] = {m: describe([f.get(m, math.nan) for f in flat]) for m in metrics}
    return out


def _metrics(agg: dict[str, dict[str, dict[str, float]]]) -> list[str]:
    seen: dict[str, None] = {}
    for per in agg.values():
        for m in per:
            seen.setdefault(m)
    return sorted(seen)


def to_csv(agg: dict[str, dict[str, dict[str, float]]]) -> str:
    """``comparison.csv``: one row per variant, ``metric:stat`` columns."""
    metrics = _metrics(agg)
    empty = {"n": 0, **dict.fromkeys(STATS[1:], math.nan)}
    rows = [[variant, *(per.get(m, empty)[s] for m in metrics for s in STATS)] for variant, per in agg.items()]
    return csv_text(["variant", *(f"{m}:{s}" for m in metrics for s in STATS)], rows)


HEADLINE = (
    "pmax",
    "policy_satisfaction",
    "safe_policy_satisfaction",
    "max_expected_rounds",
    "horizon_metrics.expected_rounds",
    "safe_horizon_metrics.expected_rounds",
    "horizon_metrics.p_no_violation",
    "monte_carlo.p_round_before_violation.estimate",
    "safe_monte_carlo.p_round_before_violation.estimate",
    "monte_carlo.mean_rounds",
    "safe_monte_carlo.mean_rounds",
    "value_error",
    "unsafe_visits",
    "violation_steps",
    "env_steps",
    "wall_time_s",
)
"""Metrics of the headline table of ``comparison.md``, in this order, where present."""


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "–"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    return f"{x:.4g}"


def to_markdown(
    agg: dict[str, dict[str, dict[str, float]]], title: str, description: str = "", failures: Iterable[str] = ()
) -> str:
    """``comparison.md``: a headline table (mean ± sd [95% CI]) and every metric below."""
    metrics = _metrics(agg)
    head = [m for m in HEADLINE if m in metrics]
    lines = [f"# {title}", ""]
    if description:
        lines += [description, ""]
    runs = {v: max((d["n"] for d in per.values()), default=0) for v, per in agg.items()}
    lines.append("Mean ± standard deviation over runs, 95% confidence interval of the mean in brackets.")
    lines.append("")

    def table(names: list[str]) -> list[str]:
        out = ["| metric | " + " | ".join(f"{v} ({runs[v]} runs)" for v in agg) + " |"]
        out.append("|---|" + "---|" * len(agg))
        for m in names:
            cells = []
            for per in agg.values():
                d = per.get(m)
                if d is None or d["n"] == 0:
                    cells.append("–")
                elif d["n"] == 1 or not math.isfinite(d["sd"]) or d["sd"] <= 1e-9 * max(1.0, abs(d["mean"])):
                    cells.append(_fmt(d["mean"]))
                else:
                    cells.append(f"{_fmt(d['mean'])} ± {_fmt(d['sd'])} [{_fmt(d['ci95_low'])}, {_fmt(d['ci95_high'])}]")
            out.append(f"| `{m}` | " + " | ".join(cells) + " |")
        return out

    lines += table(head)
    rest = [m for m in metrics if m not in head]
    if rest:
        lines += ["", "## Every metric", ""] + table(rest)
    failures = list(failures)
    if failures:
        lines += ["", "## Failed runs", ""] + [f"- {f}" for f in failures]
    return "\n".join(lines) + "\n"
