"""The learner contract: what the trainer drives and what every evaluation reads.

Both learners implement it: :class:`deepqsq.learners.algorithm1.TabularRunner`
(Algorithm 1 on tables) and :class:`deepqsq.deep.runner.DQNRunner` (DQN over the
product). A learner holds ``runs`` independent runs that learn in lockstep.

The training side (``warm_up`` ... ``load_state_dict``) is what
:class:`~deepqsq.training.trainer.Trainer` calls. The evaluation side is three
small members; everything built on them (greedy policies on the exact product,
state values, Monte Carlo rollouts, trajectories) is written once, in
:mod:`deepqsq.learners.evaluation`, and reads Eq. 25 through
:func:`deepqsq.learners.scoring.eq25_scores`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from deepqsq.safety.base import SafetyModel


@runtime_checkable
class Learner(Protocol):
    """``runs`` runs of one learning algorithm over one product."""

    runs: int
    """Independent runs (run ``r`` is seeded ``train.seed + r``)."""
    task: Any
    """The compiled task (:class:`~deepqsq.product.Task`)."""
    model: Any
    """The environment's exact model (:class:`~deepqsq.models.ExplicitMDP`), or None."""
    beta: float
    """The weight of the safety values in Eq. 25 (0 with safety values off)."""

    # ------------------------------------------------------------ training
    def warm_up(self) -> None:
        """Compile or load what the first step needs; called once before training,
        not counted in the wall time, and without touching the runs' state.
        """
        ...

    def begin_episode(self, episode: int) -> None:
        """Prepare episode ``episode`` (counted from 1) and reset every run."""
        ...

    def advance(self, steps: int) -> None:
        """Advance every run by ``steps`` product steps."""
        ...

    def end_episode(self) -> dict[str, np.ndarray]:
        """Per-run statistics of the finished episode: one ``(runs,)`` array per
        metric column (:data:`deepqsq.training.trainer.METRIC_COLUMNS`, docs/training.md
        "Outputs"); counts and returns are totals over the copies a run steps.
        """
        ...

    def state_dict(self) -> dict:
        """Everything needed to continue exactly (picklable)."""
        ...

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""
        ...

    # ---------------------------------------------------------- evaluation
    def q_values(self, run: int, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """float ``(n, U)``: run ``run``'s ``Q((s, e), u)`` for model states ``s`` and
        E-LDGBA states ``e`` (environments with an exact model).
        """
        ...

    # Optional: a learner whose values are not max_u q_values (PPO: q_values are
    # log-probabilities) defines
    #     state_values(run, s, e) -> float (n,)
    # its estimate of the value of (s, e); deepqsq.learners.evaluation.state_values (and
    # with it summary.json's value_error and values_start_mean) then reads it.

    def safety_model(self, run: int) -> SafetyModel | None:
        """Run ``run``'s safety values on the model's states, or None (safety values
        off, or a learner whose safety values have no table form).
        """
        ...

    def rollout_scores(self, run: int, product, safe: bool, generator) -> np.ndarray:
        """float ``(n, U)``: the scores run ``run`` acts by greedily in the current
        rows of ``product`` (a :class:`~deepqsq.product.vector.VectorProduct`
        over :meth:`rollout_env`): ``Q``, or with ``safe`` Eq. 25. ``generator``
        (a ``torch.Generator``) draws any samples the scores need, so that
        evaluating never touches a training stream.
        """
        ...

    def rollout_env(self, run: int, n: int):
        """A fresh :class:`~deepqsq.product.batch_env.BatchEnv` of ``n`` copies of the
        environment, for evaluation rollouts.
        """
        ...
