"""Learners as models, in the style of Stable-Baselines3 (docs/models-api.md).

* :class:`QLearning` (Algorithm 1), :class:`DQN`, :class:`PPO`:
  ``Model(env, task, **settings)``, ``.learn(total_env_steps)``,
  ``.predict(obs, info)``, ``.save(path)``, ``Model.load(path, env=None)``;
* :func:`from_config`: the model a YAML configuration describes (``agent.kind`` picks
  the class from :data:`MODELS`; :func:`register_model` adds one);
* :func:`evaluate_policy`: Monte Carlo success, violation, accepting visits and
  steps to success with 95 % intervals.
"""

from deepqsq.agents.base import FORMAT_VERSION, Model
from deepqsq.agents.evaluate import Estimate, PolicyEvaluation, evaluate_policy
from deepqsq.agents.models import DQN, MODELS, PPO, QLearning, from_config, model_class, register_model

__all__ = [
    "DQN",
    "FORMAT_VERSION",
    "MODELS",
    "PPO",
    "Estimate",
    "Model",
    "PolicyEvaluation",
    "QLearning",
    "evaluate_policy",
    "from_config",
    "model_class",
    "register_model",
]
