"""Novelty for networks (``bonus.kind: rnd`` in deep mode): random network distillation.

Random network distillation (Burda et al., "Exploration by random network
distillation", ICLR 2019): a fixed, randomly initialised target network ``f`` and a
predictor ``f̂`` trained to match it on the states the run has seen. The prediction
error is small where the predictor has been trained often and large on inputs it has
rarely seen, so it acts as an inverse pseudo-count:

    r_int(x') = scale * ||f̂(x') - f(x')||² / sigma        (sigma: running std of the error)

on the network input of the state entered (``bonus.key: product``: ``[env features,
automaton features]``; ``env``: the environment features only, shared by all
automaton states). As in the tabular bonus, the intrinsic reward trains a second value,
``Q_int``, a Double DQN of its own with discount ``bonus.gamma`` and no terminal states
(novelty does not end with the task), on the same replayed batches
(:func:`intrinsic_batch`); the selector ranks ``Q + beta Q_s + Q_int``, while the
task's ``Q``, its rewards and every reported metric are those without the bonus.

The error is computed when a batch is replayed (with the predictor as it is then, in
the same forward pass that trains the predictor on the states entered of that batch),
so states are learned in proportion to how often they were visited.
"""

from __future__ import annotations

import dataclasses

import torch

from deepqsq.deep.networks import MLP, adam
from deepqsq.deep.replay import Batch

EMBEDDING = 64
"""Output size of the target and predictor networks."""


class RND:
    """One run's random network distillation.

    Args:
        n_in: Input size (the columns of the network input it reads, see ``columns``).
        hidden: Hidden sizes of the target and the predictor.
        lr: Adam learning rate of the predictor.
        columns: Number of leading input columns read (``bonus.key: env``: the
            environment features), or None for all.
        device: Torch device; seed: initialisation seed (target and predictor differ).

    """

    def __init__(self, n_in: int, hidden, lr: float, columns: int | None, device, seed: int) -> None:
        torch.manual_seed(seed + 31337)
        self.columns = columns
        self.target = MLP(n_in, hidden, EMBEDDING).to(device).requires_grad_(False)
        self.predictor = MLP(n_in, hidden, EMBEDDING).to(device)
        self.opt = adam(self.predictor.parameters(), lr, device)
        # Running moments of the squared error (Chan et al.'s parallel update).
        self.count, self.mean, self.m2 = 0, 0.0, 0.0

    def _x(self, obs: torch.Tensor) -> torch.Tensor:
        return obs if self.columns is None else obs[:, : self.columns]

    def error(self, obs: torch.Tensor) -> torch.Tensor:
        """``(n,)``: ``||f̂(x) - f(x)||²`` per row (differentiable in the predictor)."""
        x = self._x(obs)
        return (self.predictor(x) - self.target(x)).pow(2).sum(dim=1)

    def _normalised(self, err: torch.Tensor) -> torch.Tensor:
        std = (self.m2 / (self.count - 1)) ** 0.5 if self.count > 1 else 1.0
        return err.detach() / max(std, 1e-8)

    @torch.no_grad()
    def reward(self, obs: torch.Tensor) -> torch.Tensor:
        """``(n,)``: the squared error over its running standard deviation (1 until the
        moments have two samples).
        """
        return self._normalised(self.error(obs))

    def update(self, obs: torch.Tensor) -> torch.Tensor:
        """One predictor step on ``obs``; the moments take in the batch's errors.

        Returns:
            ``(n,)``: :meth:`reward` of ``obs`` as it was before the step (one forward
            pass serves both).

        """
        err = self.error(obs)
        reward = self._normalised(err)
        loss = err.mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        e = err.detach().double().cpu().numpy()
        n, m, m2 = len(e), float(e.mean()), float(((e - e.mean()) ** 2).sum())
        total = self.count + n
        delta = m - self.mean
        self.mean += delta * n / total
        self.m2 += m2 + delta**2 * self.count * n / total
        self.count = total
        return reward

    def state_dict(self) -> dict:
        return {
            "target": self.target.state_dict(),
            "predictor": self.predictor.state_dict(),
            "opt": self.opt.state_dict(),
            "moments": (self.count, self.mean, self.m2),
        }

    def load_state_dict(self, d: dict) -> None:
        self.target.load_state_dict(d["target"])
        self.predictor.load_state_dict(d["predictor"])
        self.opt.load_state_dict(d["opt"])
        self.count, self.mean, self.m2 = d["moments"]


def intrinsic_batch(
    batch: Batch, r_int: torch.Tensor, scale: float, gamma: float, eps_from: int | None = None
) -> Batch:
    """The batch ``Q_int`` learns from: reward ``scale * r_int(x')``, discount ``gamma``
    on every transition, never terminal, no bound from the task's returns (the other
    fields unchanged).

    Args:
        batch: A replayed batch.
        r_int: ``(n,)``: :meth:`RND.reward` of ``batch.next_obs``.
        scale: ``bonus.scale``.
        gamma: ``bonus.gamma``.
        eps_from: With ``bonus.key: env``, the first ε-action index: ε-moves, which
            leave the environment where it is, earn nothing.

    """
    r = scale * r_int
    if eps_from is not None:
        r = torch.where(batch.action >= eps_from, torch.zeros_like(r), r)
    return dataclasses.replace(
        batch,
        reward=r.to(batch.reward.dtype),
        discount=torch.full_like(batch.discount, gamma),
        terminal=torch.zeros_like(batch.terminal),
        bound=torch.full_like(batch.bound, float("-inf")),
    )
