"""PPO's networks: the policy head over product actions and the value network.

Product actions are the environment's ``A`` actions followed by the automaton's
``k`` ε-actions; the available ones are the product's mask ``U(x)``
(:meth:`~deepqsq.product.vector.VectorProduct.action_mask`).

* :class:`CategoricalPolicy`: logits over all ``A + k`` product actions; the
  distribution is torchrl's ``MaskedCategorical`` over ``U(x)``. The logits are
  ``f_theta(x) + offset`` where ``offset`` is a constant input per state (learned
  safety values, docs/ppo.md "Safety values on the policy"; zeros without them).
* The value network is a separate MLP ``V_phi(x)`` (as Stable-Baselines3's
  ``MlpPolicy`` for PPO: no shared layers, tanh, orthogonal initialisation).

Both are wrapped for torchrl's ``ClipPPOLoss`` by :func:`deepqsq.ppo.modules.torchrl_modules`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


class CrossFeatures(nn.Module):
    """``[x, vec(f ⊗ a)]``: the network input ``x = [f, a]`` (environment features
    ``f``, automaton features ``a``: one-hot LDGBA state and frontier bits) followed by
    every product ``f_i a_j`` (``ppo.cross_features``). The first layer then has
    weights of its own for each automaton state, so what the policy learned for one
    stage of the task (go to ``goal1``) does not carry over to the next by
    generalisation (keep going to ``goal1`` once it is visited).

    Args:
        env_dim: Size of ``f`` (the first ``env_dim`` inputs).
        n_in: Size of ``x``.

    """

    def __init__(self, env_dim: int, n_in: int) -> None:
        super().__init__()
        self.env_dim, self.n_in = int(env_dim), int(n_in)
        self.n_out = self.n_in + self.env_dim * (self.n_in - self.env_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f, a = x[..., : self.env_dim], x[..., self.env_dim :]
        return torch.cat([x, (f.unsqueeze(-1) * a.unsqueeze(-2)).flatten(-2)], dim=-1)


def mlp(n_in: int, hidden: Sequence[int], n_out: int, out_gain: float, cross: int = 0) -> nn.Sequential:
    """A tanh MLP with orthogonal weights (gain sqrt(2) on hidden layers, ``out_gain``
    on the last) and zero biases, as Stable-Baselines3 initialises PPO's networks;
    with ``cross`` (the environment features' size) its input goes through
    :class:`CrossFeatures` first.
    """
    layers: list[nn.Module] = []
    last = n_in
    if cross:
        layers.append(CrossFeatures(cross, n_in))
        last = layers[0].n_out
    for h in hidden:
        layer = nn.Linear(last, h)
        nn.init.orthogonal_(layer.weight, gain=math.sqrt(2))
        nn.init.zeros_(layer.bias)
        layers += [layer, nn.Tanh()]
        last = h
    out = nn.Linear(last, n_out)
    nn.init.orthogonal_(out.weight, gain=out_gain)
    nn.init.zeros_(out.bias)
    layers.append(out)
    return nn.Sequential(*layers)


class StateHeads(nn.Module):
    """One MLP per E-LDGBA state (``ppo.state_heads``): the output at a product state
    ``(s, e)`` is ``net_e(f(s))``, the network of ``e`` on the environment features
    only. Nothing is shared between automaton states, so what the policy learns for
    one stage of the task (go to ``goal2``) cannot pull the policy of another stage
    (go to ``goal1``) along, as shared layers do (docs/ppo.md, "State heads").

    The state ``e`` is read off the input ``x = [f, a]``: the row of ``keys`` (the
    product's automaton features, one row per E-LDGBA state) nearest to ``a``; states
    whose features coincide share the first such row's network. Each minibatch row
    goes through its own state's network only, so a forward pass costs about what one
    MLP costs.

    Args:
        env_dim: Size of ``f`` (the first ``env_dim`` inputs).
        keys: float ``(E, m)``: the automaton features of every E-LDGBA state.
        hidden, n_out, out_gain: As for :func:`mlp`.

    """

    def __init__(self, env_dim: int, keys: torch.Tensor, hidden: Sequence[int], n_out: int, out_gain: float) -> None:
        super().__init__()
        self.env_dim, self.n_out = int(env_dim), int(n_out)
        self.register_buffer("keys", torch.as_tensor(keys, dtype=torch.float32))
        self.nets = nn.ModuleList(mlp(self.env_dim, hidden, n_out, out_gain) for _ in range(len(self.keys)))

    def state_index(self, x: torch.Tensor) -> torch.Tensor:
        """int: the E-LDGBA state of every input row."""
        a = x[..., self.env_dim :]
        return (a.unsqueeze(-2) - self.keys).abs().sum(-1).argmin(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        index = self.state_index(x)
        f = x[..., : self.env_dim]
        out = x.new_zeros((*x.shape[:-1], self.n_out))
        for k in torch.unique(index).tolist():
            rows = index == k
            out[rows] = self.nets[k](f[rows])
        return out


def network(
    n_in: int,
    hidden: Sequence[int],
    n_out: int,
    out_gain: float,
    cross: int = 0,
    keys: torch.Tensor | None = None,
    env_dim: int = 0,
) -> nn.Module:
    """:class:`StateHeads` when ``keys`` (the automaton features per E-LDGBA state,
    ``ppo.state_heads``) are given, else :func:`mlp` (with ``cross``).
    """
    if keys is not None:
        return StateHeads(env_dim, keys, hidden, n_out, out_gain)
    return mlp(n_in, hidden, n_out, out_gain, cross)


class CategoricalPolicy(nn.Module):
    """Logits ``f_theta(x) + offset`` over the ``n_actions`` product actions.

    Args:
        obs_dim: Network input size (the product's flattened observation).
        n_actions: Product actions (environment actions, then ε-actions).
        hidden: Hidden layer sizes.
        cross: The environment features' size for :class:`CrossFeatures` (0: off).
        keys: The automaton features per E-LDGBA state for :class:`StateHeads` (None: one MLP).
        env_dim: The environment features' size (with ``keys``).

    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: Sequence[int],
        cross: int = 0,
        keys: torch.Tensor | None = None,
        env_dim: int = 0,
    ) -> None:
        super().__init__()
        self.net = network(obs_dim, hidden, n_actions, 0.01, cross, keys, env_dim)

    def forward(self, obs: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        return self.net(obs) + offset


def masked_log_probs(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``log pi(u | x)`` over the available actions ``mask`` (``-inf`` elsewhere):
    the log-probabilities of ``MaskedCategorical(logits, mask)``.
    """
    return torch.log_softmax(logits.masked_fill(~mask, float("-inf")), dim=-1)


def value_net(
    obs_dim: int,
    hidden: Sequence[int],
    cross: int = 0,
    keys: torch.Tensor | None = None,
    env_dim: int = 0,
    out_gain: float = 1.0,
) -> nn.Module:
    """``V_phi(x)``: a tanh MLP with one output (``cross``, ``keys``: as for the policy;
    ``out_gain``: the orthogonal gain of its last layer, ``ppo.value_gain``).
    """
    return network(obs_dim, hidden, 1, out_gain, cross, keys, env_dim)
