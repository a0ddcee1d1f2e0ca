"""Networks of the deep learner (PyTorch): Q-network, safety status, transition model.

* :class:`MLP`: the Q-network ``Q(x, .)`` over the product's flattened observation
  (one output per product action) and the body of the others; :class:`DuelingQ`, the
  dueling form of the Q-network (``dqn.dueling``).
* :class:`EnsembleQ`: ``K`` Q-networks acting and bootstrapping by their mean
  (``dqn.ensemble``).
* :class:`SafetyNet`: ``u(s)``, the probability that an environment state is safe
  (Eq. 17, or Eq. 21's average under noisy labels), from its features.
* :class:`CategoricalTransition`: ``P̄(d | s, a)`` over the 5 grid displacements
  (stay, up, down, left, right), Eq. 22-23 with an exact sum.
* :class:`MixtureTransition`: ``P̄(Δ | s, a)`` as a Gaussian mixture over 2-D
  displacements, Eq. 22-23 by sampling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


def adam(params, lr: float, device) -> torch.optim.Adam:
    """Adam over ``params``: the fused kernel on CPU and CUDA (one kernel for all
    parameters, about 20% faster per step than ``foreach`` on the small networks
    here), ``foreach`` elsewhere. Same algorithm either way.
    """
    fused = torch.device(device).type in ("cpu", "cuda")
    return torch.optim.Adam(params, lr=lr, fused=True) if fused else torch.optim.Adam(params, lr=lr, foreach=True)


class MLP(nn.Module):
    """A ReLU multilayer perceptron.

    Args:
        n_in: Input size.
        hidden: Sizes of the hidden layers.
        n_out: Output size.

    """

    def __init__(self, n_in: int, hidden: Sequence[int], n_out: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        last = n_in
        for h in hidden:
            layers += [nn.Linear(last, h), nn.ReLU()]
            last = h
        layers.append(nn.Linear(last, n_out))
        self.net = nn.Sequential(*layers)
        self._linears = [m for m in layers if isinstance(m, nn.Linear)]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The layers' own operations (``linear``, then ``relu`` between), called directly:
        the same values as ``self.net(x)`` without a module call per layer (about 5 us
        each, a tenth of a 16-row forward pass).
        """
        *hidden, last = self._linears
        for layer in hidden:
            x = torch.relu(nn.functional.linear(x, layer.weight, layer.bias))
        return nn.functional.linear(x, last.weight, last.bias)


class DuelingQ(nn.Module):
    """A dueling Q-network (Wang et al. 2016): a ReLU body, then a state value ``V(x)``
    and advantages ``A(x, u)`` combined as ``Q(x, u) = V(x) + A(x, u) - mean_u A(x, u)``
    (``dqn.dueling``).

    Args:
        n_in: Input size.
        hidden: Sizes of the body's hidden layers (at least one).
        n_out: Actions.

    """

    def __init__(self, n_in: int, hidden: Sequence[int], n_out: int) -> None:
        super().__init__()
        *body, last = hidden
        self.body = nn.Sequential(MLP(n_in, body, last), nn.ReLU())
        self.value = nn.Linear(last, 1)
        self.advantage = nn.Linear(last, n_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.body(x)
        a = self.advantage(h)
        return self.value(h) + a - a.mean(dim=-1, keepdim=True)


class SafetyNet(nn.Module):
    """``u(s) = sigmoid(logit(s))``, trained with binary cross-entropy on visited states."""

    def __init__(self, n_in: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.body = MLP(n_in, hidden, 1)

    def logit(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logit(x))


class CategoricalTransition(nn.Module):
    """``P̄(d | s, a)`` for ``n_classes`` displacements; input ``[features, one_hot(a)]``."""

    def __init__(self, n_in: int, n_actions: int, hidden: Sequence[int], n_classes: int = 5) -> None:
        super().__init__()
        self.n_actions = n_actions
        self.body = MLP(n_in + n_actions, hidden, n_classes)

    def logits(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        onehot = nn.functional.one_hot(a, self.n_actions).to(x.dtype)
        return self.body(torch.cat([x, onehot], dim=-1))

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.logits(x, a), dim=-1)


class MixtureTransition(nn.Module):
    """A ``k``-component diagonal Gaussian mixture over 2-D displacements."""

    def __init__(self, n_in: int, n_actions: int, hidden: Sequence[int], components: int = 3) -> None:
        super().__init__()
        self.n_actions = n_actions
        self.k = components
        self.body = MLP(n_in + n_actions, hidden, components * 5)

    def params(self, x: torch.Tensor, a: torch.Tensor):
        """``(log weights (.., k), means (.., k, 2), log stds (.., k, 2))``."""
        onehot = nn.functional.one_hot(a, self.n_actions).to(x.dtype)
        out = self.body(torch.cat([x, onehot], dim=-1)).view(*x.shape[:-1], self.k, 5)
        log_w = torch.log_softmax(out[..., 0], dim=-1)
        mean = out[..., 1:3]
        log_std = out[..., 3:5].clamp(-7.0, 2.0)
        return log_w, mean, log_std

    def nll(self, x: torch.Tensor, a: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
        """Mean negative log-likelihood of observed displacements."""
        log_w, mean, log_std = self.params(x, a)
        z = (delta.unsqueeze(-2) - mean) / log_std.exp()
        log_comp = -0.5 * (z * z).sum(-1) - log_std.sum(-1) - math.log(2 * math.pi)
        return -(torch.logsumexp(log_w + log_comp, dim=-1)).mean()

    def sample(self, x: torch.Tensor, a: torch.Tensor, n: int, generator: torch.Generator) -> torch.Tensor:
        """``(n, .., 2)`` displacement samples."""
        log_w, mean, log_std = self.params(x, a)
        comp = torch.multinomial(log_w.exp().reshape(-1, self.k), n, replacement=True, generator=generator)
        comp = comp.T.reshape(n, *log_w.shape[:-1])
        idx = comp.unsqueeze(-1).unsqueeze(-1).expand(*comp.shape, 1, 2)
        m = torch.gather(mean.expand(n, *mean.shape), -2, idx).squeeze(-2)
        s = torch.gather(log_std.exp().expand(n, *log_std.shape), -2, idx).squeeze(-2)
        noise = torch.randn(m.shape, generator=generator, dtype=m.dtype)
        return m + s * noise


class EnsembleQ(nn.Module):
    """``K`` Q-networks of one architecture, each initialised on its own (``dqn.ensemble``).

    :meth:`forward` is the members' mean, ``Q̄(x, .) = (1/K) sum_k Q_k(x, .)``: what the
    run acts by and what the Double DQN targets are built from (Ensemble DQN, Anschel et
    al. 2017); :meth:`members` gives each member's values, what the loss trains. ``K``
    members cost about ``K`` times one network's update time (measured on CPU, batch
    256, 2 x 256 dueling: 3.0 times for ``K = 3``; running them as one batched call with
    :func:`torch.vmap` was slower there).

    Args:
        members: The ``K >= 1`` networks.

    """

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.nets = nn.ModuleList(members)

    def members(self, x: torch.Tensor) -> torch.Tensor:
        """``(K, B, U)``: each member's values of a batch ``x`` of shape ``(B, d)``."""
        return torch.stack([net(x) for net in self.nets])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.members(x).mean(dim=0)
