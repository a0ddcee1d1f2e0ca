"""Evaluating a training run: one path for periodic evaluation and the final summary.

A learner's greedy policies are evaluated the same way after every
``train.eval_every``-th episode (rows of ``evaluations.csv``) and at the end
(entries of ``summary.json``):

* environments with an exact model: every run's greedy policy ``argmax Q`` (and,
  with safety values, the safe greedy policy ``argmax Q + beta Q_s``, the rule the
  agent acts by, Eq. 25) on the explicit product
  (:func:`deepqsq.learners.evaluation.greedy_policy`): its exact satisfaction
  probability next to Pmax, and the horizon-bounded metrics with
  ``H = steps_per_episode`` (E[rounds within H] next to the most any policy can
  expect: it tells a policy that works the task from a safe random walk when both
  satisfy it with probability 1; docs/paper.md R10). The final summary adds the
  value error ``max_s |U(s, q0) - Pmax(s)|`` over the start states.
* environments without one (the navigation world, generic gymnasium envs): greedy
  Monte Carlo rollouts (:func:`deepqsq.learners.evaluation.monte_carlo`) of
  ``train.eval_episodes`` episodes periodically and 1,000 at the end, with Wilson
  intervals.

Evaluation reads the learner and never changes it: a run with periodic evaluation
trains exactly as one without.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import deepqsq.learners.evaluation as learner_eval

EVAL_SWEEPS = 5_000
"""Interval-iteration sweeps allowed per learned policy where its chain's LU
certificate is not tight (a wandering learned policy): the reported precision says
what was reached, and the result does not depend on the machine's speed."""

FINAL_MC_EPISODES = 1_000
"""Monte Carlo rollouts per run and policy in the final summary."""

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
"""The columns of ``evaluations.csv`` (NaN, written empty, where one does not apply)."""

MC_KEYS = ("p_no_violation", "p_round_before_violation", "mean_rounds", "mean_unsafe_visits")


def _point(value: Any) -> float:
    return value["estimate"] if isinstance(value, dict) else value


class Evaluation:
    """The evaluation of one run directory's learner.

    Args:
        learner: The :class:`~deepqsq.learners.base.Learner`.
        config: The resolved configuration.

    """

    def __init__(self, learner, config) -> None:
        self.learner = learner
        self.config = config
        self.horizon = config.train.steps_per_episode
        self.prefixes = ("", "safe_") if config.safety.enabled else ("",)
        self._exact = None

    # -------------------------------------------------------------- exact
    def _tables(self):
        """``(product, PmaxResult, max E[rounds within H])``, computed once."""
        if self._exact is None:
            from deepqsq.exact import build_product, max_expected_rounds, pmax

            learner = self.learner
            product = build_product(learner.model, learner.task)
            res = pmax(learner.model, learner.task, product=product, warn=False)
            self._exact = (product, res, max_expected_rounds(product, self.horizon)[0])
        return self._exact

    def exact_policies(self) -> dict[str, list[dict[str, Any]]]:
        """Per prefix (``""``: ``argmax Q``, ``"safe_"``: Eq. 25) and run: the exact
        ``satisfaction``, its ``precision`` and the horizon ``metrics``.
        """
        from deepqsq.exact import horizon_metrics, policy_satisfaction

        product, _, _ = self._tables()
        out = {}
        for prefix in self.prefixes:
            rows = []
            for pol in learner_eval.greedy_policy(self.learner, product, safe=prefix == "safe_"):
                sat = policy_satisfaction(product, pol, warn=False, max_sweeps=EVAL_SWEEPS)
                metrics = horizon_metrics(product, pol, self.horizon, warn=False, max_sweeps=EVAL_SWEEPS)
                rows.append({"satisfaction": sat.probability, "precision": sat.precision, "metrics": metrics.as_dict()})
            out[prefix] = rows
        return out

    def monte_carlo(self, episodes: int) -> dict[str, list[dict[str, Any]]]:
        """Per prefix and run: greedy rollouts (:func:`deepqsq.learners.evaluation.monte_carlo`)."""
        return {
            prefix: learner_eval.monte_carlo(self.learner, episodes, self.horizon, safe=prefix == "safe_")
            for prefix in self.prefixes
        }

    # ----------------------------------------------------------- periodic
    def periodic(self, episode: int) -> list[dict[str, Any]]:
        """One ``evaluations.csv`` row per run (but ``run``, ``episode``, ``env_steps``)."""
        runs = self.learner.runs
        rows = [dict.fromkeys(COLUMNS[3:], math.nan) for _ in range(runs)]
        if self.learner.model is not None:
            _, res, max_rounds = self._tables()
            for prefix, per_run in self.exact_policies().items():
                for row, ev in zip(rows, per_run, strict=True):
                    row.update(method="exact", pmax=res.pmax, max_expected_rounds=max_rounds)
                    row[f"{prefix}satisfaction"] = ev["satisfaction"]
                    row[f"{prefix}expected_rounds"] = ev["metrics"]["expected_rounds"]
            return rows
        for prefix, per_run in self.monte_carlo(self.config.train.eval_episodes).items():
            for row, mc in zip(rows, per_run, strict=True):
                row["method"] = "monte_carlo"
                for k in MC_KEYS:
                    row[f"mc_{prefix}{k}"] = _point(mc[k])
        return rows

    # -------------------------------------------------------------- final
    def final(self) -> tuple[dict[str, Any], np.ndarray | None]:
        """The evaluation entries of ``summary.json`` (docs/training.md "Outputs") and
        Pmax per model state (None without a model).
        """
        if self.learner.model is None:
            out: dict[str, Any] = {}
            for prefix, per_run in self.monte_carlo(FINAL_MC_EPISODES).items():
                out[f"{prefix}monte_carlo"] = per_run
                out[f"{prefix}monte_carlo_mean"] = {k: float(np.mean([_point(m[k]) for m in per_run])) for k in MC_KEYS}
            return out, None
        learner, model, task = self.learner, self.learner.model, self.learner.task
        product, res, max_rounds = self._tables()
        policies = self.exact_policies()
        values = learner_eval.state_values(learner)  # (R, S, E)
        starts = model.start_states
        start_e = task.automaton.next[task.automaton.initial, model.letters(task.ldgba.aps)][starts]
        errors = [float(np.max(np.abs(v[starts, start_e] - res.per_state[starts]))) for v in values]
        out = {
            "pmax": res.pmax,
            "pmax_is_zero": bool(res.pmax <= 0.0),
            "pmax_precision": res.precision,
            "product_states": product.n_states,
            "value_error": errors,
            "value_error_max": float(max(errors)),
            "values_start_mean": [float(v[starts, start_e] @ model.initial[starts]) for v in values],
            "max_expected_rounds": max_rounds,
        }
        for prefix, per_run in policies.items():
            sats = [p["satisfaction"] for p in per_run]
            out[f"{prefix}policy_satisfaction"] = sats
            out[f"{prefix}policy_satisfaction_mean"] = float(np.mean(sats))
            out[f"{prefix}policy_satisfaction_precision"] = [p["precision"] for p in per_run]
            metrics = [p["metrics"] for p in per_run]
            out[f"{prefix}horizon_metrics"] = metrics
            mean = {
                k: float(np.mean([m[k] for m in metrics]))
                for k in ("p_no_violation", "expected_rounds", "p_round_before_violation")
            }
            out[f"{prefix}horizon_metrics_mean"] = {**mean, "horizon": self.horizon}
        return out, res.per_state


def training_totals(rows: list[list[Any]], runs: int) -> dict[str, Any]:
    """Per-run totals over all episodes from the metrics rows."""
    from deepqsq.stats import describe
    from deepqsq.training.trainer import column

    run = column(rows, "run")
    out: dict[str, Any] = {}
    for name, col in (
        ("product_steps", "steps"),
        ("env_steps_per_run", "env_steps"),
        ("unsafe_visits", "unsafe_visits"),
        ("rounds", "rounds"),
        ("violation_steps", "violation_steps"),
        ("violation_episodes", "violated"),
    ):
        values = column(rows, col)
        out[name] = [int(values[run == r].sum()) for r in range(runs)]
    out["env_steps"] = int(sum(out["env_steps_per_run"]))
    out["unsafe_visits_mean"] = float(np.mean(out["unsafe_visits"]))
    out["unsafe_visits_stats"] = describe(out["unsafe_visits"])
    return out
