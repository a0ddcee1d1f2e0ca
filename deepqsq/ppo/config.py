"""Validation of the ``ppo`` section and of the shared keys PPO does not read.

Called by the loader (:func:`deepqsq.config.loader.from_dict`) on every config: the
``ppo`` section's ranges are checked always (as the ``dqn`` section's are); the keys
of other learners that PPO would silently ignore are refused only with
``agent.kind: ppo``.
"""

from __future__ import annotations

from typing import Any

from deepqsq.errors import ConfigError

REFUSED_WITH_PPO: tuple[tuple[str, str, str], ...] = (
    ("agent", "counterfactual", "PPO learns on-policy from the steps it takes; relabelled steps are off-policy"),
    ("agent", "planning_sweeps", "PPO plans nothing"),
    ("explore", "kind", "PPO samples its own policy (ppo.entropy_coef keeps it exploring)"),
    ("explore", "schedule", "PPO samples its own policy"),
    ("explore", "start", "PPO samples its own policy"),
    ("explore", "end", "PPO samples its own policy"),
    ("explore", "decay_episodes", "PPO samples its own policy"),
    ("benchmark", "metric", "the Reward Machines metric counts the steps of agent.kind: tabular or dqn"),
)
"""Shared keys that PPO does not read, with the reason: set to anything but their
default with ``agent.kind: ppo``, they are refused."""


def check_ppo(c: Any) -> None:
    """Refuse a bad ``ppo`` section, or a key PPO would ignore (one-line errors).

    Args:
        c: The :class:`~deepqsq.config.schema.Config`.

    Raises:
        ConfigError: Naming the key and the problem.

    """

    def need(ok: bool, key: str, what: str) -> None:
        if not ok:
            raise ConfigError(f"{key} {what}")

    p = c.ppo
    need(p.n_envs >= 1, "ppo.n_envs", f"= {p.n_envs} must be at least 1")
    need(p.rollout_steps >= 1, "ppo.rollout_steps", f"= {p.rollout_steps} must be at least 1")
    need(p.epochs >= 1, "ppo.epochs", f"= {p.epochs} must be at least 1")
    need(p.minibatch_size >= 1, "ppo.minibatch_size", f"= {p.minibatch_size} must be at least 1")
    need(
        p.minibatch_size <= p.rollout_steps * p.n_envs,
        "ppo.minibatch_size",
        f"= {p.minibatch_size} is more than a rollout holds (ppo.rollout_steps x ppo.n_envs = "
        f"{p.rollout_steps * p.n_envs})",
    )
    need(0 < p.lr <= 1, "ppo.lr", f"= {p.lr} must lie in (0, 1]")
    need(0 < p.clip < 1, "ppo.clip", f"= {p.clip} must lie in (0, 1)")
    need(0 <= p.gae_lambda <= 1, "ppo.gae_lambda", f"= {p.gae_lambda} must lie in [0, 1]")
    need(p.entropy_coef >= 0, "ppo.entropy_coef", f"= {p.entropy_coef} must be 0 or more")
    need(p.value_coef > 0, "ppo.value_coef", f"= {p.value_coef} must be positive")
    need(p.max_grad_norm >= 0, "ppo.max_grad_norm", f"= {p.max_grad_norm} must be 0 or more")
    need(-5 <= p.log_std_init <= 2, "ppo.log_std_init", f"= {p.log_std_init} must lie in [-5, 2]")
    need(len(p.hidden) >= 1, "ppo.hidden", "needs at least one layer")
    for h in p.hidden:
        need(1 <= h <= 4096, "ppo.hidden", f"= {list(p.hidden)}: sizes must lie in [1, 4096]")
    if c.agent.kind != "ppo":
        return
    for section, key, why in REFUSED_WITH_PPO:
        value = getattr(getattr(c, section), key)
        default = getattr(type(getattr(c, section))(), key)
        if value != default:
            raise ConfigError(f"{section}.{key} = {value} is not used by agent.kind: ppo ({why})")
