"""The product of Definition 4 over a :class:`BatchEnv`, for the deep learner.

The automaton side of every step is :func:`deepqsq.product.law.automaton_step`, the
one batched implementation of the step law (shared with the gymnasium wrapper). The
network input of a row is ``[env features, one_hot(q), frontier bits]`` (the
product's flattened observation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import deepqsq.product.law as law
from deepqsq.product.batch_env import BatchEnv
from deepqsq.product.task import Task


@dataclass
class VectorStep(law.LawStep):
    """:class:`~deepqsq.product.law.LawStep` of every row plus what the environment side
    adds (arrays of shape ``(n,)``).

    Attributes:
        truncated: The environment cut the episode off (a time limit; not a terminal
            state, so learners bootstrap through it).
        unsafe: The state entered carries an unsafe label (environment moves only).
        violated: The E-LDGBA state after the step is a rejecting sink.

    """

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
        self.action_dim = int(getattr(env, "action_dim", 0))
        """The size of a Box environment action (0: discrete; then the one environment
        action is "move", its value passed to :meth:`step` in ``env_actions``)."""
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
        return self.task.action_mask(self.env.available(), self.e)

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        """Start the given rows anew: ``e = delta((q0, F), L(s0))``."""
        self.env.reset(rows, rng)
        self.e[rows] = law.start(self.task, self.env.letters()[rows], self.tphi, rows)

    def step(
        self, actions: np.ndarray, active: np.ndarray, rng: np.random.Generator, env_actions: np.ndarray | None = None
    ) -> VectorStep:
        """One product action per active row (with a Box environment action,
        ``env_actions``: float ``(n, action_dim)``, the values of the rows that move).
        """
        actions = np.asarray(actions, dtype=np.int64)
        is_eps = actions >= self.n_env_actions
        env_ok = active & ~is_eps & self.env.available()[self._rows, np.where(is_eps, 0, actions)]
        if env_actions is None:
            self.env.step(actions, np.flatnonzero(env_ok), rng)
        else:
            self.env.step(actions, np.flatnonzero(env_ok), rng, env_actions)
        eps_action = np.where(active & is_eps, actions - self.n_env_actions, -1)
        out = law.automaton_step(self.task, self.e, self.env.letters(), env_ok, eps_action, self.tphi)
        self.e = out.eldgba
        return VectorStep(
            **vars(out),
            truncated=env_ok & self.env.truncated() & ~out.terminated,
            unsafe=env_ok & self.env.unsafe(),
            violated=self.auto.violation[out.eldgba],
        )
