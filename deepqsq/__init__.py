"""deepqsq: safe reinforcement learning under LTL tasks.

The package is organised by concern; heavy modules (Spot, scipy, torch, qiskit) are
imported on first use, so ``import deepqsq`` is fast. The main entry points are
re-exported lazily:

* :func:`deepqsq.translate`: LTL → LDGBA (:mod:`deepqsq.automata`);
* :class:`deepqsq.Task`, :class:`deepqsq.ProductEnv`, :class:`deepqsq.ProductVectorEnv`:
  the product MDP (:mod:`deepqsq.product`);
* :func:`deepqsq.pmax`, :func:`deepqsq.policy_satisfaction`,
  :func:`deepqsq.horizon_metrics`: exact evaluation (:mod:`deepqsq.exact`);
* :class:`deepqsq.ExplicitMDP`: exact models (:mod:`deepqsq.models`);
* :class:`deepqsq.QLearning`, :class:`deepqsq.DQN`, :class:`deepqsq.PPO`: learners as
  models (learn, predict, save, load) and :func:`deepqsq.evaluate_policy`
  (:mod:`deepqsq.agents`);
* :func:`deepqsq.train`: a training run from Python, as ``deepqsq train`` runs it
  (:mod:`deepqsq.api`), with :class:`deepqsq.Callback` hooks and
  :class:`deepqsq.TensorBoardLogger`.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "translate": "deepqsq.automata",
    "LDGBA": "deepqsq.automata",
    "ELDGBA": "deepqsq.automata",
    "Task": "deepqsq.product",
    "ProductEnv": "deepqsq.product",
    "ProductVectorEnv": "deepqsq.product",
    "pmax": "deepqsq.exact",
    "policy_satisfaction": "deepqsq.exact",
    "horizon_metrics": "deepqsq.exact",
    "build_product": "deepqsq.exact",
    "ExplicitMDP": "deepqsq.models",
    "make_env": "deepqsq.envspec",
    "train": "deepqsq.api",
    "TrainingResult": "deepqsq.api",
    "Callback": "deepqsq.training.callbacks",
    "QLearning": "deepqsq.agents",
    "DQN": "deepqsq.agents",
    "PPO": "deepqsq.agents",
    "evaluate_policy": "deepqsq.agents",
    "TensorBoardLogger": "deepqsq.training.callbacks",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'deepqsq' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
