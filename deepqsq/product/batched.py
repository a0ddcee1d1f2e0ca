"""The product of Definition 4 for many runs at once, on numpy tables.

:class:`BatchedProduct` steps ``n`` independent runs of an exact model in lockstep
with a task's E-LDGBA. It is the speed path for tabular learning and follows the
single :class:`~deepqsq.product.env.ProductEnv` over a
:class:`~envs.model_env.ModelEnv` exactly: run ``i`` seeded with ``seeds[i]`` and
given the same actions produces the same states, rewards and flags (each run draws
one uniform per reset and per environment step from its own stream, none for an
ε-move or an unavailable action, which is a no-op).

State per run: the environment state ``s`` and the E-LDGBA state ``e`` (which holds
the LDGBA state ``q`` and the frontier ``T``), plus ``T_Phi`` when shaping.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.kernels import product_tables, start_run, step_batch
from deepqsq.product.task import Task
from deepqsq.rng import UniformStreams


@dataclass
class ProductStep:
    """The outcome of one batched step; every field has shape ``(n,)``.

    Attributes:
        state: Environment state after the step.
        eldgba: E-LDGBA state after the step.
        reward: Eq. 11 (plus Eq. 13 shaping when enabled).
        discount: Eq. 12.
        accepting: The step removed an accepting set from the frontier.
        round_completed: The step completed a round (``B``).
        violated: The automaton is in the violation sink.
        rejected: The automaton is in a rejecting sink (violation included).
        unsafe: ``L(s') ∩ L_us ≠ ∅``.
        epsilon: The action was an ε-action.
        valid: The action was available.
        terminated: The episode ends (:attr:`Task.terminal`: a sink under
            ``on_violation="terminate"``, a done state under ``on_accept="terminate"``).

    """

    state: np.ndarray
    eldgba: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    accepting: np.ndarray
    round_completed: np.ndarray
    violated: np.ndarray
    rejected: np.ndarray
    unsafe: np.ndarray
    epsilon: np.ndarray
    valid: np.ndarray
    terminated: np.ndarray


class BatchedProduct:
    """``n`` runs of ``model x task`` stepped together.

    Args:
        model: The environment's exact model.
        task: The compiled task.
        seeds: One seed per run (its random stream).

    """

    def __init__(self, model: ExplicitMDP, task: Task, seeds: Sequence[int | None]) -> None:
        self.model = model
        self.task = task
        self.n = len(seeds)
        self.streams = UniformStreams(list(seeds))
        self.automaton = task.automaton
        self.tables = product_tables(model, task)
        self.n_env_actions = model.n_actions
        self.n_actions = model.n_actions + self.automaton.n_eps
        self.state = np.zeros(self.n, dtype=np.int64)
        self.eldgba = np.zeros(self.n, dtype=np.int64)
        self.tphi = np.zeros((self.n, self.automaton.n_states), dtype=np.bool_)
        self._f = np.zeros((self.n, 2))
        self._b = np.zeros((self.n, 4), dtype=np.bool_)

    def action_mask(self, idx: np.ndarray | None = None) -> np.ndarray:
        """bool ``(n, A + n_eps)`` (or for runs ``idx``): available actions."""
        s = self.state if idx is None else self.state[idx]
        e = self.eldgba if idx is None else self.eldgba[idx]
        eps = self.automaton.eps_available[e]
        return np.concatenate([self.model.available[s], eps], axis=1)

    def reset(self, mask: np.ndarray | None = None, states: np.ndarray | None = None) -> None:
        """Start new episodes for the runs in ``mask`` (all when None).

        Args:
            mask: bool ``(n,)``: runs to reset.
            states: Optional start states for those runs (default: sampled from the
                model's initial distribution). A uniform is drawn either way.

        """
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        u = self.streams.draw(mask)
        starts = self.model.sample_start(u) if states is None else np.asarray(states, dtype=np.int64)
        for r in np.flatnonzero(mask):
            self.state[r] = starts[r]
            self.eldgba[r] = start_run(self.tables, int(starts[r]), self.tphi, int(r))

    def step(self, actions: np.ndarray) -> ProductStep:
        """Apply one product action per run."""
        actions = np.asarray(actions, dtype=np.int64).reshape(self.n)
        if ((actions < 0) | (actions >= self.n_actions)).any():
            raise ValueError(f"actions must lie in [0, {self.n_actions - 1}]")
        is_eps = actions >= self.n_env_actions
        env_ok = ~is_eps & self.model.available[self.state, np.where(is_eps, 0, actions)]
        u = self.streams.draw(env_ok)
        step_batch(self.tables, self.state, self.eldgba, actions, u, self.tphi, self._f, self._b)
        s1, e1 = self.state.copy(), self.eldgba.copy()
        auto = self.automaton
        rejected = auto.sink[e1]
        return ProductStep(
            state=s1,
            eldgba=e1,
            reward=self._f[:, 0].copy(),
            discount=self._f[:, 1].copy(),
            accepting=self._b[:, 0].copy(),
            round_completed=self._b[:, 1].copy(),
            violated=auto.violation[e1],
            rejected=rejected,
            unsafe=self.tables.unsafe[s1],
            epsilon=self._b[:, 2].copy(),
            valid=self._b[:, 3].copy(),
            terminated=self.task.terminal[e1] & ~is_eps,
        )
