"""The model classes: one per learner, each a :class:`~deepqsq.agents.base.Model`
naming its learner and the configuration section it owns.
"""

from __future__ import annotations

import numpy as np

from deepqsq.agents.base import Model


class QLearning(Model):
    """Tabular QSQ-learning (the paper's Algorithm 1) over product states; its
    keyword arguments are the ``agent`` section's (``learning_rate``, ``planning_sweeps``,
    ``q_init``, ...). Needs an environment with an exact model (the tables are indexed by
    model state); the numba kernel is its fast path.
    """

    algorithm = "tabular"
    section = "agent"


class DQN(Model):
    """Double DQN over the product's flattened observation (the ``dqn`` section:
    ``hidden``, ``lr``, ``n_envs``, ``buffer_size``, ...), with learned safety values on
    grids and the navigation world (``safety={"enabled": False}`` elsewhere).
    """

    algorithm = "dqn"
    section = "dqn"


class PPO(Model):
    """Proximal policy optimisation over the product (the ``ppo`` section): a masked
    categorical policy over environment actions and ε-actions, or for ``Box`` actions a
    squashed Gaussian beside a discrete choice among the ε-actions.
    """

    algorithm = "ppo"
    section = "ppo"

    def _sample(self, scores: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A draw from the policy: its scores are log-probabilities."""
        logp = np.where(mask, scores, -np.inf)
        p = np.exp(logp - logp.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        u = rng.random(len(p))[:, None]
        return np.minimum((p.cumsum(axis=1) < u).sum(axis=1), p.shape[1] - 1)
