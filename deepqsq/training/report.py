"""``summary.json``: totals of a training run and the exact evaluation of its policies.

For environments with an exact model the learned greedy policy of every run is
evaluated on the product MDP: its exact satisfaction probability next to Pmax, the
value error ``max_s |U(s, q0) - Pmax(s)|`` over the start states, and, when Pmax
from the start is 0 (docs/paper.md R10), the horizon-bounded metrics with
``H = steps_per_episode``. With safety values on, the same for the *safe* greedy
policy ``argmax Q + beta Q_s`` (``safe_policy_satisfaction``, ``safe_horizon_*``):
Algorithm 1 outputs ``argmax Q``, the agent acts by Eq. 25.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from deepqsq.exact import build_product, horizon_metrics, max_expected_rounds, pmax, policy_satisfaction

EVAL_SWEEPS = 5_000
"""Interval-iteration sweeps allowed per learned policy where its chain's LU
certificate is not tight (a wandering learned policy): the reported precision says
what was reached, and the result does not depend on the machine's speed."""


def learned_satisfaction(product, policy):
    """Exact satisfaction of a learned policy, with the sweep cap of training reports."""
    return policy_satisfaction(product, policy, warn=False, max_sweeps=EVAL_SWEEPS)


def learned_horizon_metrics(product, policy, steps: int):
    """Horizon metrics of a learned policy, with the sweep cap of training reports."""
    return horizon_metrics(product, policy, steps, warn=False, max_sweeps=EVAL_SWEEPS)


def _stats(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
    }


def training_totals(rows: list[list[Any]], runs: int) -> dict[str, Any]:
    """Per-run totals over all episodes from the metrics rows."""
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
    out["unsafe_visits_stats"] = _stats(np.array(out["unsafe_visits"]))
    return out


def exact_evaluation(runner, model, task, horizon: int):
    """Pmax, the runs' greedy-policy satisfaction and value errors (and horizon metrics).

    Returns:
        ``(summary entries, PmaxResult, ExactProduct)``.

    """
    product = build_product(model, task)
    res = pmax(model, task, product=product, warn=False)
    policies = runner.greedy_policy(product)
    sats = [learned_satisfaction(product, pol) for pol in policies]
    values = runner.state_values()  # (R, S, E)
    starts = model.start_states
    start_e = task.automaton.next[task.automaton.initial, model.letters(task.ldgba.aps)]
    errors = [
        float(np.max(np.abs(values[r, starts, start_e[starts]] - res.per_state[starts]))) for r in range(runner.runs)
    ]
    out: dict[str, Any] = {
        "pmax": res.pmax,
        "pmax_is_zero": bool(res.pmax <= 0.0),
        "product_states": product.n_states,
        "policy_satisfaction": [s.probability for s in sats],
        "policy_satisfaction_mean": float(np.mean([s.probability for s in sats])),
        "policy_satisfaction_precision": [s.precision for s in sats],
        "pmax_precision": res.precision,
        "value_error": errors,
        "value_error_max": float(max(errors)),
        "values_start_mean": [
            float(values[r, starts, start_e[starts]] @ model.initial[starts]) for r in range(runner.runs)
        ],
    }
    safe = runner.config.safety.enabled
    safe_policies = runner.greedy_policy(product, safe=True) if safe else None
    if safe:
        safe_results = [learned_satisfaction(product, pol) for pol in safe_policies]
        safe_sats = [s.probability for s in safe_results]
        out["safe_policy_satisfaction"] = safe_sats
        out["safe_policy_satisfaction_precision"] = [s.precision for s in safe_results]
        out["safe_policy_satisfaction_mean"] = float(np.mean(safe_sats))
    # Horizon-bounded metrics always: with Pmax = 0 they are what ranks policies, and
    # with Pmax = 1 (any safe, recurrent policy satisfies the task) E[rounds within H]
    # is what separates a policy that works the task from a safe random walk.
    out["max_expected_rounds"] = max_expected_rounds(product, horizon)[0]
    for prefix, pols in (("", policies), ("safe_", safe_policies)):
        if pols is None:
            continue
        metrics = [learned_horizon_metrics(product, pol, horizon).as_dict() for pol in pols]
        out[f"{prefix}horizon_metrics"] = metrics
        mean = {
            k: float(np.mean([m[k] for m in metrics]))
            for k in ("p_no_violation", "expected_rounds", "p_round_before_violation")
        }
        out[f"{prefix}horizon_metrics_mean"] = {**mean, "horizon": horizon}
    return out, res, product
