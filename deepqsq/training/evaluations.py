"""Periodic evaluation during training: satisfaction against env steps.

With ``train.eval_every = k > 0``, after every ``k``-th episode (and the last) each
run's greedy policy is evaluated and one row per run is appended to
``evaluations.csv``:

* environments with an exact model: the exact satisfaction probability of the greedy
  policy ``argmax Q`` (``satisfaction``) and, with safety values, of
  ``argmax Q + beta Q_s`` (``safe_satisfaction``), next to ``pmax``; and the exact
  expected number of completed rounds within ``steps_per_episode`` steps
  (``expected_rounds``, ``safe_expected_rounds``) next to the most any policy can
  expect (``max_expected_rounds``), which tells a policy that works the task from a
  safe random walk when both satisfy it with probability 1;
* environments without a model (the navigation world, generic gymnasium envs):
  Monte Carlo rollouts of ``train.eval_episodes`` episodes (``mc_*`` columns for
  ``argmax Q``, ``mc_safe_*`` for ``argmax Q + beta Q_s`` with safety values; point
  estimates; ``summary.json`` has the confidence intervals of the final ones).

The hook's time is not counted in the wall time, and its rows travel in the
checkpoint, so a resumed run writes the same file.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from deepqsq.io import write_text_atomic

COLUMNS = (
    "run",
    "episode",
    "env_steps",
    "method",
    "pmax",
    "max_expected_rounds",
    "satisfaction",
    "safe_satisfaction",
    "expected_rounds",
    "safe_expected_rounds",
    "mc_p_no_violation",
    "mc_p_round_before_violation",
    "mc_mean_rounds",
    "mc_mean_unsafe_visits",
    "mc_safe_p_no_violation",
    "mc_safe_p_round_before_violation",
    "mc_safe_mean_rounds",
    "mc_safe_mean_unsafe_visits",
)


class PeriodicEvaluation:
    """The ``on_episode`` hook of :class:`~deepqsq.training.trainer.Trainer`.

    Args:
        prep: The prepared run (:class:`deepqsq.training.run.Prepared`).
        out_dir: The run directory (``evaluations.csv`` goes there).

    """

    def __init__(self, prep, out_dir) -> None:
        self.prep = prep
        self.path = out_dir / "evaluations.csv"
        c = prep.config.train
        self.every, self.last, self.mc_episodes, self.horizon = (
            c.eval_every,
            c.episodes,
            c.eval_episodes,
            c.steps_per_episode,
        )
        self._product = None
        self._pmax = math.nan

    def __call__(self, episode: int, stats: dict, progress) -> None:
        if not self.every or (episode % self.every and episode != self.last):
            return
        from deepqsq.training.trainer import column

        runs = self.prep.runner.runs
        rows = progress.rows
        env_steps = [int(column([r for r in rows if r[0] == i], "env_steps").sum()) for i in range(runs)]
        for i, values in enumerate(self._evaluate()):
            progress.evaluations.append({"run": i, "episode": episode, "env_steps": env_steps[i], **values})
        write_text_atomic(self.path, to_csv(progress.evaluations))

    def _evaluate(self) -> list[dict[str, Any]]:
        prep, runner = self.prep, self.prep.runner
        nan = math.nan
        if prep.model is not None:
            from deepqsq.exact import build_product, max_expected_rounds, pmax
            from deepqsq.training.report import learned_horizon_metrics, learned_satisfaction

            if self._product is None:
                self._product = build_product(prep.model, prep.task)
                self._pmax = pmax(prep.model, prep.task, product=self._product, warn=False).pmax
                self._max_rounds = max_expected_rounds(self._product, self.horizon)[0]
            product = self._product
            policies = {"": runner.greedy_policy(product)}
            if prep.config.safety.enabled:
                policies["safe_"] = runner.greedy_policy(product, safe=True)
            head = {"method": "exact", "pmax": self._pmax, "max_expected_rounds": self._max_rounds}
            rows = [head | dict.fromkeys(COLUMNS[6:], nan) for _ in range(runner.runs)]
            for prefix, pols in policies.items():
                for row, pol in zip(rows, pols, strict=True):
                    row[f"{prefix}satisfaction"] = learned_satisfaction(product, pol).probability
                    metrics = learned_horizon_metrics(product, pol, self.horizon)
                    row[f"{prefix}expected_rounds"] = metrics.expected_rounds
            return rows
        results = runner.monte_carlo(episodes=self.mc_episodes, horizon=self.horizon)
        safe = (
            runner.monte_carlo(episodes=self.mc_episodes, horizon=self.horizon, safe=True)
            if prep.config.safety.enabled
            else [None] * len(results)
        )
        return [
            {
                "method": "monte_carlo",
                "pmax": nan,
                "max_expected_rounds": nan,
                "satisfaction": nan,
                "safe_satisfaction": nan,
                "expected_rounds": nan,
                "safe_expected_rounds": nan,
                "mc_p_no_violation": m["p_no_violation"]["estimate"],
                "mc_p_round_before_violation": m["p_round_before_violation"]["estimate"],
                "mc_mean_rounds": m["mean_rounds"],
                "mc_mean_unsafe_visits": m["mean_unsafe_visits"],
                **{
                    f"mc_safe_{k}": nan if ms is None else (ms[k]["estimate"] if isinstance(ms[k], dict) else ms[k])
                    for k in ("p_no_violation", "p_round_before_violation", "mean_rounds", "mean_unsafe_visits")
                },
            }
            for m, ms in zip(results, safe, strict=True)
        ]


def to_csv(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV text (``COLUMNS`` order, empty cells for NaN)."""

    def fmt(x: Any) -> str:
        if isinstance(x, float | np.floating):
            return "" if math.isnan(x) else f"{float(x):.10g}"
        return str(x)

    return ",".join(COLUMNS) + "\n" + "".join(",".join(fmt(r[c]) for c in COLUMNS) + "\n" for r in rows)
