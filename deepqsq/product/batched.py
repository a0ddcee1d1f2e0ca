"""The product of Definition 4 for many runs at once, on numpy tables.

:class:`BatchedProduct` steps ``n`` independent runs of an exact model in lockstep
with a task's E-LDGBA. It is the speed path for tabular learning and follows the
single :class:`~deepqsq.product.env.ProductEnv` over a
:class:`~envs.model_env.ModelEnv` exactly: run ``i`` seeded with ``seeds[i]`` and
given the same actions produces the same states, rewards and flags (each run draws
one uniform per reset and per environment step from its own stream, none for an
ε-move).

State per run: the environment state ``s`` and the E-LDGBA state ``e`` (which holds
the LDGBA state ``q`` and the frontier ``T``), plus ``T_Phi`` when shaping.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from deepqsq.models.mdp import ExplicitMDP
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
        terminated: The episode ends (a sink under ``on_violation="terminate"``).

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
        auto = task.automaton
        self.automaton = auto
        self.n_env_actions = model.n_actions
        self.n_actions = model.n_actions + auto.n_eps
        self.letters = model.letters(task.ldgba.aps)
        self.unsafe_states = model.label_mask(task.unsafe)
        self.state = np.zeros(self.n, dtype=np.int64)
        self.eldgba = np.zeros(self.n, dtype=np.int64)
        self.tphi = np.zeros((self.n, auto.n_states), dtype=bool) if task.shaping else None
        # One table of available actions per product state: (S, E, A + n_eps).
        self._env_available = model.available
        self._eps_available = auto.eps_available
        self._rows = np.arange(self.n)

    def action_mask(self, idx: np.ndarray | None = None) -> np.ndarray:
        """bool ``(n, A + n_eps)`` (or for runs ``idx``): available actions."""
        s = self.state if idx is None else self.state[idx]
        e = self.eldgba if idx is None else self.eldgba[idx]
        return np.concatenate([self._env_available[s], self._eps_available[e]], axis=1)

    def reset(self, mask: np.ndarray | None = None, states: np.ndarray | None = None) -> None:
        """Start new episodes for the runs in ``mask`` (all when None).

        Args:
            mask: bool ``(n,)``: runs to reset.
            states: Optional start states for those runs (default: sampled from the
                model's initial distribution). A uniform is drawn either way.

        """
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        u = self.streams.draw(mask)
        idx = np.flatnonzero(mask)
        s = self.model.sample_start(u[idx]) if states is None else np.asarray(states, dtype=np.int64)[idx]
        self.state[idx] = s
        self.eldgba[idx] = self.automaton.next[self.automaton.initial, self.letters[s]]
        if self.tphi is not None:
            self.tphi[idx] = self.task.shaping_initial
            self.tphi[idx, self.eldgba[idx]] = False

    def step(self, actions: np.ndarray) -> ProductStep:
        """Apply one product action per run."""
        actions = np.asarray(actions, dtype=np.int64)
        auto, task, model = self.automaton, self.task, self.model
        s0, e0 = self.state, self.eldgba
        is_eps = actions >= self.n_env_actions
        env_a = np.where(is_eps, 0, actions)
        u = self.streams.draw(~is_eps)
        valid_env = model.available[s0, env_a] & ~is_eps
        s1 = np.where(valid_env, model.sample_next(s0, env_a, u), s0)
        letter = self.letters[s1]
        eps_k = np.where(is_eps, actions - self.n_env_actions, 0)
        eps_target = auto.eps_next[e0, eps_k] if auto.n_eps else np.full(self.n, -1)
        valid_eps = is_eps & (eps_target >= 0)
        e1 = np.where(is_eps, np.where(valid_eps, eps_target, e0), auto.next[e0, letter])
        accepting = auto.accepting[e0, letter] & ~is_eps
        completed = auto.round[e0, letter] & ~is_eps
        reward = np.where(is_eps, 0.0, task.reward_table[e0, letter])
        discount = np.where(is_eps, task.gamma_F, task.discount_table[e0, letter])
        if self.tphi is not None:
            env_step = ~is_eps
            reward = reward + np.where(env_step, task.shaping_bonus(accepting, self.tphi[self._rows, e1]), 0.0)
            reset_rows = np.flatnonzero(completed)
            self.tphi[reset_rows] = task.shaping_initial
            visit = np.flatnonzero(env_step & ~accepting)
            self.tphi[visit, e1[visit]] = False
        self.state, self.eldgba = s1, e1
        rejected = auto.sink[e1]
        return ProductStep(
            state=s1,
            eldgba=e1,
            reward=reward,
            discount=discount,
            accepting=accepting,
            round_completed=completed,
            violated=auto.violation[e1],
            rejected=rejected,
            unsafe=self.unsafe_states[s1],
            epsilon=is_eps,
            valid=valid_env | valid_eps,
            terminated=rejected & task.terminate_on_sink & ~is_eps,
        )
