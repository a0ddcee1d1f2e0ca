"""Rollout storage and GAE with the product's per-step discount.

A rollout holds ``T`` vector steps of a run's ``n`` copies, step-major (``(T, n,
...)`` arrays). Each step keeps its own next observation (the state entered, before
any restart), so that a copy whose episode is cut (a time limit, the end of a
training episode, ``train.max_episode_steps``) bootstraps from the value of where it
stood, and a copy that restarts within the rollout does not leak its new episode
into the old one's advantages.

GAE (Schulman et al. 2016) with the discount of each step, the product's Eq. 12
(``gamma_F`` on ordinary steps, ``r_F`` on accepting ones):

    delta_t = r_t + gamma_t (1 - term_t) V(x_{t+1}) - V(x_t)
    A_t     = delta_t + gamma_t lambda (1 - done_t) A_{t+1}

with ``done_t`` the end of the trajectory at ``t`` (terminal or cut) and ``term_t``
a terminal step (no bootstrap). :func:`gae` hands this to torchrl's
``generalized_advantage_estimate``, which accepts a discount per step.
"""

from __future__ import annotations

import numpy as np
import torch

FIELDS: dict[str, tuple[str, str]] = {
    # name: (dtype, shape kind)
    "obs": ("float32", "obs"),
    "next_obs": ("float32", "obs"),
    "mask": ("bool", "actions"),
    "offset": ("float32", "actions"),
    "action": ("int64", "scalar"),
    "log_prob": ("float32", "scalar"),
    "reward": ("float32", "scalar"),
    "discount": ("float32", "scalar"),
    "done": ("bool", "scalar"),
    "terminated": ("bool", "scalar"),
    "valid": ("bool", "scalar"),
    "env_move": ("bool", "scalar"),
    "safe_next": ("float32", "scalar"),
    "disp_class": ("int64", "scalar"),
    "displacement": ("float32", "pair"),
}


class Rollout:
    """``steps`` vector steps of ``n`` copies.

    Args:
        steps: Vector steps per rollout (``ppo.rollout_steps``).
        n: Copies.
        obs_dim: Network input size.
        n_actions: Product actions (mask and offset width).
        env_action_dim: Box environment actions: their dimension (an extra
            ``env_action`` field, the squashed action in ``[-1, 1]``); 0 for discrete.

    """

    def __init__(self, steps: int, n: int, obs_dim: int, n_actions: int, env_action_dim: int = 0) -> None:
        self.steps, self.n = int(steps), int(n)
        shapes = {"obs": (obs_dim,), "actions": (n_actions,), "scalar": (), "pair": (2,)}
        self.data = {
            name: np.zeros((self.steps, self.n, *shapes[kind]), dtype=dtype) for name, (dtype, kind) in FIELDS.items()
        }
        if env_action_dim:
            self.data["env_action"] = np.zeros((self.steps, self.n, env_action_dim), dtype=np.float32)
        self.t = 0

    @property
    def full(self) -> bool:
        return self.t >= self.steps

    def add(self, **fields: np.ndarray) -> None:
        """Write step ``t`` (every field, ``(n, ...)`` each) and move on."""
        for name, value in fields.items():
            self.data[name][self.t] = value
        self.t += 1

    def cut(self, rows: np.ndarray) -> None:
        """The trajectories of ``rows`` end after the last stored step (their copies
        restart): no advantage flows back across the restart.
        """
        if self.t > 0:
            self.data["done"][self.t - 1, rows] = True

    def clear(self) -> None:
        self.t = 0

    def state_dict(self) -> dict:
        return {"t": self.t, "data": {k: v[: self.t].copy() for k, v in self.data.items()}}

    def load_state_dict(self, s: dict) -> None:
        self.t = int(s["t"])
        for k, v in s["data"].items():
            self.data[k][: self.t] = v


def gae(
    reward: torch.Tensor,
    discount: torch.Tensor,
    value: torch.Tensor,
    next_value: torch.Tensor,
    done: torch.Tensor,
    terminated: torch.Tensor,
    lmbda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and value targets (``A_t + V(x_t)``) of a rollout (module docstring).

    Args:
        reward, discount, value, next_value: float ``(T, n)``.
        done, terminated: bool ``(T, n)``.
        lmbda: GAE's lambda.

    Returns:
        float ``(T, n)`` advantages and value targets.

    """
    from torchrl.objectives.value.functional import generalized_advantage_estimate

    def batch_time(x: torch.Tensor) -> torch.Tensor:  # (T, n) -> (n, T, 1), time on dim -2
        return x.transpose(0, 1).unsqueeze(-1)

    adv, target = generalized_advantage_estimate(
        batch_time(discount),
        lmbda,
        batch_time(value),
        batch_time(next_value),
        batch_time(reward),
        batch_time(done),
        batch_time(terminated),
        time_dim=-2,
    )
    return adv.squeeze(-1).transpose(0, 1), target.squeeze(-1).transpose(0, 1)
