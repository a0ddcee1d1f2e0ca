"""Deep mode learns: DQN on the 20 x 20 slippery grid reaches most of the best possible rounds.

A real training run of ``configs/deep/grid20_dqn.yaml`` (300,800 env steps, learned safety
values, counterfactual replay) at a fixed seed and one torch thread (float reductions
differ between thread counts), judged by the exact evaluation of the product: the safe
greedy policy (argmax Q + beta Q_s, what the agent acts with) must expect at least 0.8 of
``max_expected_rounds``, the most rounds any policy can expect within one 400-step episode
(18.84, computed from the model by value iteration, independently of the learner). An
untrained network expects about 0 rounds (after 25,600 env steps still 5e-8), so the test
fails when learning stops. Measured at one thread on the 2-core development machine:
17.87, 16.89 and 16.31 rounds (0.95, 0.90, 0.87 of the best) for seeds 0, 1 and 2,
satisfaction 1 = Pmax in all three, 62-70 s of wall time each with other jobs on the
machine; the test runs seed 0.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from deepqsq.config import load_config
from deepqsq.training.run import prepare, train

ROOT = Path(__file__).resolve().parents[1]
SHARE = 0.8
"""The share of ``max_expected_rounds`` the learned policy must reach (issue 31)."""


@pytest.mark.slow
def test_dqn_safe_greedy_policy_reaches_most_of_the_best_rounds(tmp_path):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        config = load_config(ROOT / "configs/deep/grid20_dqn.yaml", ["train.seed=0", "train.plots=false"])
        summary = train(prepare(config), tmp_path / "run", progress=False)
    finally:
        torch.set_num_threads(threads)
    best = summary["max_expected_rounds"]
    assert 18.5 < best < 19.2, best  # the layout and the task are the ones the threshold was set for
    safe = summary["safe_horizon_metrics_mean"]
    assert summary["safe_policy_satisfaction_mean"] == pytest.approx(summary["pmax"], abs=1e-6)
    assert safe["expected_rounds"] >= SHARE * best, (safe, best)
