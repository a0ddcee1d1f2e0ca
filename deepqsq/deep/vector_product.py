"""The product of Definition 4 over a :class:`BatchEnv`, for the deep learner.

Same semantics as :class:`deepqsq.product.ProductEnv` (label of the state entered,
ε-actions move the automaton only, unavailable actions are no-ops, Eq. 11-15 rewards
and discounts from the task's tables), written with numpy over the ``n`` rows. The
network input of a row is ``[env features, one_hot(q), frontier bits]`` (the
product's flattened observation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepqsq.deep.batch_env import BatchEnv
from deepqsq.product.task import Task


@dataclass
class VectorStep:
    """One step of every row (arrays of shape ``(n,)``)."""

    reward: np.ndarray
    discount: np.ndarray
    accepting: np.ndarray
    round_completed: np.ndarray
    epsilon: np.ndarray
    valid: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    unsafe: np.ndarray
    violated: np.ndarray


class VectorProduct:
    """``env x task`` for ``env.n`` rows.

    Args:
        env: The batched environment.
        task: The compiled task.

    """

    def __init__(self, env: BatchEnv, task: Task) -> None:
        self.env = env
        self.task = task
        auto = task.automaton
        self.auto = auto
        self.n = env.n
        self.n_env_actions = env.n_actions
        self.n_actions = env.n_actions + auto.n_eps
        ldgba = task.ldgba
        onehot = np.eye(ldgba.n_states, dtype=np.float32)[auto.q]
        self.automaton_features = np.concatenate([onehot, auto.frontier_bits.astype(np.float32)], axis=1)
        self.obs_dim = env.feature_dim + self.automaton_features.shape[1]
        self.e = np.zeros(self.n, dtype=np.int64)
        self.tphi = np.zeros((self.n, auto.n_states), dtype=bool)
        self._rows = np.arange(self.n)

    def observe(self, e: np.ndarray | None = None, features: np.ndarray | None = None) -> np.ndarray:
        """float32 ``(n, obs_dim)``: the network input (optionally for other ``e``)."""
        e = self.e if e is None else e
        features = self.env.features() if features is None else features
        return np.concatenate([features, self.automaton_features[e]], axis=1)

    def action_mask(self) -> np.ndarray:
        """bool ``(n, A + n_eps)``."""
        return np.concatenate([self.env.available(), self.auto.eps_available[self.e]], axis=1)

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        """Start the given rows anew: ``e = delta((q0, F), L(s0))``."""
        self.env.reset(rows, rng)
        letters = self.env.letters()[rows]
        self.e[rows] = self.auto.next[self.auto.initial, letters]
        if self.task.shaping:
            self.tphi[rows] = self.task.shaping_initial
            self.tphi[rows, self.e[rows]] = False

    def step(self, actions: np.ndarray, active: np.ndarray, rng: np.random.Generator) -> VectorStep:
        """One product action per active row."""
        auto, task = self.auto, self.task
        actions = np.asarray(actions, dtype=np.int64)
        is_eps = actions >= self.n_env_actions
        env_ok = active & ~is_eps & self.env.available()[self._rows, np.where(is_eps, 0, actions)]
        moving = np.flatnonzero(env_ok)
        e0 = self.e.copy()
        self.env.step(actions, moving, rng)
        letters = self.env.letters()
        e_env = auto.next[e0, letters]
        eps_target = (
            auto.eps_next[e0, np.where(is_eps, actions - self.n_env_actions, 0)] if auto.n_eps else np.full(self.n, -1)
        )
        eps_ok = active & is_eps & (eps_target >= 0)
        e1 = np.where(env_ok, e_env, np.where(eps_ok, eps_target, e0))
        accepting = env_ok & auto.accepting[e0, letters]
        completed = env_ok & auto.round[e0, letters]
        reward = np.where(env_ok, task.reward_table[e0, letters], 0.0)
        discount = np.where(env_ok, task.discount_table[e0, letters], task.gamma_F)
        if task.shaping:
            bonus = np.where(env_ok, task.shaping_bonus(accepting, self.tphi[self._rows, e1]), 0.0)
            reward = reward + bonus
            self.tphi[np.flatnonzero(completed)] = task.shaping_initial
            visit = np.flatnonzero(env_ok & ~accepting & ~completed)
            self.tphi[visit, e1[visit]] = False
        self.e = e1
        terminated = env_ok & auto.sink[e1] & task.terminate_on_sink
        cut = getattr(self.env, "last_truncated", None)  # a generic env that cut its episode off
        truncated = np.zeros(self.n, dtype=bool) if cut is None else env_ok & cut & ~terminated
        return VectorStep(
            reward=reward,
            discount=discount,
            accepting=accepting,
            round_completed=completed,
            epsilon=is_eps & active,
            valid=env_ok | eps_ok,
            terminated=terminated,
            truncated=truncated,
            unsafe=env_ok & self.env.unsafe(),
            violated=auto.violation[e1],
        )
