"""Exact evaluation: product MDP, Pmax, policy satisfaction, horizon metrics."""

from deepqsq.exact.evaluate import (
    HorizonMetrics,
    PmaxResult,
    PmaxZeroWarning,
    Satisfaction,
    horizon_metrics,
    max_expected_rounds,
    pmax,
    policy_satisfaction,
)
from deepqsq.exact.product import ExactProduct, build_product

__all__ = [
    "ExactProduct",
    "HorizonMetrics",
    "PmaxResult",
    "PmaxZeroWarning",
    "Satisfaction",
    "build_product",
    "horizon_metrics",
    "max_expected_rounds",
    "pmax",
    "policy_satisfaction",
]
