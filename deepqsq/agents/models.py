"""The model classes: one per learner, each a :class:`~deepqsq.agents.base.Model`
naming its learner and the configuration section it owns, registered by its
``agent.kind`` (:func:`register_model`), so that a configuration file maps one to one
onto a model (:func:`from_config`, ``deepqsq train --save-model``).
"""

from __future__ import annotations

import gymnasium as gym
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

    def _finish(self, d, actions: np.ndarray):
        """For a ``Box`` environment action: ``{"env": values, "epsilon": k}`` as
        :class:`~deepqsq.ProductEnv` takes it (``k`` 0 moves the environment with the
        squashed mean of the Gaussian head, ``k`` > 0 takes ε-action ``k - 1``); the
        product's discrete index otherwise.
        """
        if not isinstance(self.env.action_space, gym.spaces.Box):
            return actions
        auto = self.task.automaton
        onehot = np.eye(self.task.ldgba.n_states, dtype=np.float32)[auto.q[d.e]]
        obs = np.concatenate([d.features, onehot, auto.frontier_bits[d.e].astype(np.float32)], axis=1)
        values = self.learner.state[0].greedy_env_action(obs).astype(np.float32)
        eps = np.where(actions < 1, 0, actions)  # product index 0 is "move"; 1 + k is ε-action k
        return {"env": values, "epsilon": eps.astype(np.int64)}

    def _sample(self, scores: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A draw from the policy: its scores are log-probabilities."""
        logp = np.where(mask, scores, -np.inf)
        p = np.exp(logp - logp.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        u = rng.random(len(p))[:, None]
        return np.minimum((p.cumsum(axis=1) < u).sum(axis=1), p.shape[1] - 1)


MODELS: dict[str, type[Model]] = {}
"""The model class of each ``agent.kind``."""


def register_model(cls: type[Model]) -> type[Model]:
    """Register a model class under its ``algorithm`` (usable as a class decorator)."""
    MODELS[cls.algorithm] = cls
    return cls


for _cls in (QLearning, DQN, PPO):
    register_model(_cls)


def model_class(kind: str) -> type[Model]:
    """The model class of ``agent.kind`` ``kind``.

    Raises:
        ConfigError: For a kind without a model class.

    """
    from deepqsq.errors import ConfigError

    try:
        return MODELS[kind]
    except KeyError:
        raise ConfigError(f"agent.kind = {kind!r} has no model class (known: {', '.join(sorted(MODELS))})") from None


def from_config(config, env=None, **settings) -> Model:
    """The model a configuration describes: the class of its ``agent.kind``, the
    environment of its ``env`` section (or ``env``), its task, every other section as
    the model's settings.

    Args:
        config: A :class:`~deepqsq.config.Config`, a YAML path or a mapping.
        env: An environment object or factory to use instead of ``env.id``.
        **settings: Further settings, as the model classes take them.

    """
    from deepqsq.agents.settings import base_document

    doc = base_document(config)
    kind = doc.get("agent", {}).get("kind", "tabular")
    cls = model_class(kind)
    env_arg = env if env is not None else doc.get("env", {}).get("id", "deepqsq/SafeAbsorbingGrid-v0")
    return cls(env_arg, config=doc, **settings)
