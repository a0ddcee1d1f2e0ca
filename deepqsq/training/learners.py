"""Learners by name: ``agent.kind`` in a config picks one from :data:`LEARNERS`.

Each entry says how to build the learner from what :func:`deepqsq.training.run.prepare`
validated (a factory named ``"module:attribute"``, imported only when it is built, so
this module imports no learner) and what the learner needs of the environment. A new
learner is a package of its own, a configuration section (:mod:`deepqsq.config.schema`),
one :func:`register_learner` call and, for the model API, one
:func:`deepqsq.agents.register_model`.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass
from typing import Any

from deepqsq.errors import ConfigError


@dataclass(frozen=True)
class LearnerSpec:
    """How to build one learner and what it needs.

    Attributes:
        factory: ``"module:attribute"`` of a callable ``(env, view, model, task, config,
            selector) -> Learner`` (``view``: :func:`deepqsq.contract.describe` of the env).
        needs_model: It learns on the environment's exact model (tables over its states).
        box_actions: It can act in a ``Box`` action space.
        label_noise: It simulates noisy safety labels (Eq. 21).

    """

    factory: str
    needs_model: bool = False
    box_actions: bool = False
    label_noise: bool = False


LEARNERS: dict[str, LearnerSpec] = {
    "tabular": LearnerSpec("deepqsq.training.learners:_tabular", needs_model=True, label_noise=True),
    "dqn": LearnerSpec("deepqsq.training.learners:_dqn"),
    "ppo": LearnerSpec("deepqsq.training.learners:_ppo", box_actions=True),
}
"""``agent.kind`` -> :class:`LearnerSpec`."""


def register_learner(kind: str, spec: LearnerSpec) -> None:
    """Make ``kind`` available as ``agent.kind``."""
    LEARNERS[kind] = spec


def learner_spec(kind: str) -> LearnerSpec:
    """The spec of ``agent.kind`` ``kind``.

    Raises:
        ConfigError: For an unknown kind (with the closest one).

    """
    spec = LEARNERS.get(kind)
    if spec is None:
        close = difflib.get_close_matches(kind, list(LEARNERS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"agent.kind = {kind!r} is unknown{hint}; choose one of {', '.join(sorted(LEARNERS))}")
    return spec


def build_learner(kind: str, env: Any, view: Any, model: Any, task: Any, config: Any, selector: Any) -> Any:
    """The learner ``kind`` over ``env x task``."""
    module, _, attr = learner_spec(kind).factory.partition(":")
    return getattr(importlib.import_module(module), attr)(env, view, model, task, config, selector)


def _tabular(env, view, model, task, config, selector):
    from deepqsq.learners.algorithm1 import TabularRunner

    return TabularRunner(model, task, config, selector, label_noise=view.label_noise)


def _dqn(env, view, model, task, config, selector):
    from deepqsq.deep.runner import DQNRunner

    return DQNRunner(env, task, config, selector)


def _ppo(env, view, model, task, config, selector):
    from deepqsq.ppo.runner import PPORunner

    return PPORunner(env, task, config)  # samples its own policy (deepqsq.explore.explorer)
