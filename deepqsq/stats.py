"""The statistics reports print: one place for each estimator.

* :func:`describe`: ``n, mean, sd, min, max`` and a 95% confidence interval of the
  mean from Student's t (``mean ± t_{0.975, n-1} sd / sqrt(n)``; NaN for one value)
  over the finite values (run totals in ``summary.json``, comparison aggregates);
* :func:`wilson`: a proportion with its Wilson 95% interval (Monte Carlo rollouts).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

STATS = ("n", "mean", "sd", "min", "max", "ci95_low", "ci95_high")
"""The keys of :func:`describe`."""


def t_quantile(n: int) -> float:
    """``t_{0.975}`` with ``n - 1`` degrees of freedom."""
    from scipy import stats

    return float(stats.t.ppf(0.975, n - 1))


def describe(values: Sequence[float]) -> dict[str, float]:
    """``n, mean, sd, min, max, ci95_low, ci95_high`` of the finite values (``sd``: the
    sample standard deviation; ``sd`` and the interval are NaN for fewer than two).
    """
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    n = len(v)
    if n == 0:
        return {"n": 0, **dict.fromkeys(STATS[1:], math.nan)}
    mean = sum(v) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (n - 1)) if n > 1 else math.nan
    half = t_quantile(n) * sd / math.sqrt(n) if n > 1 else math.nan
    return {
        "n": n,
        "mean": mean,
        "sd": sd,
        "min": min(v),
        "max": max(v),
        "ci95_low": mean - half,
        "ci95_high": mean + half,
    }


def wilson(successes: int, n: int, z: float = 1.96) -> dict[str, float]:
    """``{estimate, low, high}``: the proportion ``successes / n`` with its Wilson
    interval (95% for the default ``z``).
    """
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return {"estimate": p, "low": max(0.0, centre - half), "high": min(1.0, centre + half)}
