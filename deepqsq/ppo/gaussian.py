"""PPO's head for a ``Box`` environment action: move (with a squashed Gaussian) or take an ε-action.

With a ``Box`` action space the product has ``1 + k`` discrete choices: "move the
environment" (index 0, available where the environment accepts a move) and the
automaton's ε-actions ``1..k`` (available per ``U(x)``). The policy is

    pi(c, z | x) = Cat(c; softmax(logits(x) + offset) on U(x)) * [c = 0] N(z; mu(x), sigma)

and the environment receives ``a = tanh(z)`` mapped affinely onto the Box bounds
(a squashed Gaussian: Haarnoja et al. 2018, appendix C). The action stored for the
loss is ``(c, z)`` with the pre-squash ``z``, so its log-probability is exact:

    log pi(c, z | x) = log Cat(c) + [c = 0] sum_i (log N(z_i; mu_i, sigma_i) - log(1 - tanh(z_i)^2))

(the second term is the density of ``a = tanh(z)``; for an ε-action ``z`` is not
used). ``log(1 - tanh(z)^2) = 2 (log 2 - z - softplus(-2 z))``, stable for large ``|z|``.
The entropy bonus is ``H(Cat) + pi(move) * sum_i H(N(mu_i, sigma_i))`` (the Gaussian's
entropy before squashing, as Stable-Baselines3 estimates it for squashed policies).
``sigma = exp(log_std)`` is a learned parameter per action dimension.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import distributions as D
from torch import nn

from deepqsq.ppo.policy import network


def tanh_log_det(z: torch.Tensor) -> torch.Tensor:
    """``log(1 - tanh(z)^2)`` elementwise, computed stably."""
    return 2.0 * (math.log(2.0) - z - nn.functional.softplus(-2.0 * z))


class SquashedGaussianPolicy(nn.Module):
    """Logits over ``n_choices`` (move, ε-actions), the Gaussian's mean ``mu(x)`` and
    its standard deviation.

    Args:
        obs_dim: Network input size.
        n_choices: ``1 + k``.
        action_dim: The Box's size.
        hidden: Hidden layer sizes (each head has its own MLP).
        log_std_init: Initial ``log sigma``.
        cross: The environment features' size for ``ppo.cross_features`` (0: off).
        keys, env_dim: ``ppo.state_heads`` (:class:`~deepqsq.ppo.policy.StateHeads`).

    """

    def __init__(
        self,
        obs_dim: int,
        n_choices: int,
        action_dim: int,
        hidden: Sequence[int],
        log_std_init: float = 0.0,
        cross: int = 0,
        keys: torch.Tensor | None = None,
        env_dim: int = 0,
    ) -> None:
        super().__init__()
        self.logits = network(obs_dim, hidden, n_choices, 0.01, cross, keys, env_dim)
        self.mu = network(obs_dim, hidden, action_dim, 0.01, cross, keys, env_dim)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(log_std_init)))

    def forward(self, obs: torch.Tensor, offset: torch.Tensor):
        loc = self.mu(obs)
        return self.logits(obs) + offset, loc, self.log_std.exp().expand_as(loc)


class MoveOrEpsilon(D.Distribution):
    """The distribution of ``(c, z)`` above; an action is a float row ``[c, z_1..z_d]``.

    Args:
        logits: ``(..., 1 + k)``; mask: bool ``(..., 1 + k)``: the available choices.
        loc, scale: ``(..., d)``: the Gaussian before squashing.

    """

    arg_constraints: dict = {}
    has_rsample = False

    def __init__(self, logits: torch.Tensor, mask: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> None:
        self.choice = D.Categorical(logits=logits.masked_fill(~mask, float("-inf")))
        self.normal = D.Normal(loc, scale)
        super().__init__(batch_shape=logits.shape[:-1], validate_args=False)

    def log_prob(self, action: torch.Tensor) -> torch.Tensor:
        c = action[..., 0].round().long()
        z = action[..., 1:]
        move = (self.normal.log_prob(z) - tanh_log_det(z)).sum(-1)
        return self.choice.log_prob(c) + torch.where(c == 0, move, torch.zeros_like(move))

    def entropy(self) -> torch.Tensor:
        probs = self.choice.probs
        inner = torch.where(probs > 0, probs * self.choice.logits, torch.zeros_like(probs))
        return -inner.sum(-1) + probs[..., 0] * self.normal.entropy().sum(-1)

    def sample(self, sample_shape: torch.Size = torch.Size()) -> torch.Tensor:  # noqa: B008 - torch's signature
        c = self.choice.sample(sample_shape).to(self.normal.loc.dtype)
        return torch.cat([c.unsqueeze(-1), self.normal.sample(sample_shape)], dim=-1)

    @property
    def mode(self) -> torch.Tensor:
        c = self.choice.probs.argmax(-1).to(self.normal.loc.dtype)
        return torch.cat([c.unsqueeze(-1), self.normal.loc], dim=-1)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.mode


def squash(z, low, high):
    """The environment action of pre-squash ``z``: ``low + (tanh(z) + 1) (high - low) / 2``."""
    import numpy as np

    return low + (np.tanh(z) + 1.0) * 0.5 * (high - low)
