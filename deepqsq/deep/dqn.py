"""Double DQN over the product (the deep counterpart of Eq. 24).

For a transition ``(x, u, R', gamma(x), x')`` of the product the target is

    y = R' + gamma(x) * (1 - terminal) * Q_target(x', argmax_{u' ∈ U(x')} Q_online(x', u'))

(Double DQN: the online network picks the action, the target network values it; the
max runs over the actions available in ``x'`` only, so ε-actions that do not exist
there are never bootstrapped from). With ``dqn.return_bound`` the target is
``max(y, G)``, ``G`` the return the episode earned after the transition, a lower bound
on ``Q*`` in a deterministic product (:mod:`deepqsq.deep.bound`; ``-inf``, no bound,
elsewhere). The loss is the Huber loss of
``Q_online(x, u) - y`` (with ``dqn.prioritized``, each transition's weighted by its
importance weight, :mod:`deepqsq.deep.priority`), minimised with Adam; the target network follows the online
one by hard copies every ``target_update_interval`` updates or by Polyak averaging
with ``tau``. With ``dqn.ensemble: K > 1`` the Q-network is ``K`` networks
(:class:`~deepqsq.deep.networks.EnsembleQ`, and the target network its copy): the
targets and the actions use the members' mean ``Q̄``, and every member regresses to the
same target, the loss averaged over the members (Ensemble DQN, Anschel et al. 2017).
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from deepqsq.deep.networks import MLP, DuelingQ, EnsembleQ, adam
from deepqsq.deep.replay import Batch


def double_dqn_targets(
    q_online_next: torch.Tensor,
    q_target_next: torch.Tensor,
    next_mask: torch.Tensor,
    reward: torch.Tensor,
    discount: torch.Tensor,
    terminal: torch.Tensor,
) -> torch.Tensor:
    """The Double DQN targets with masked next actions and per-transition discounts.

    Args:
        q_online_next, q_target_next: ``(B, U)`` values of ``x'``.
        next_mask: bool ``(B, U)``: actions available in ``x'``.
        reward, discount: ``(B,)``: ``R'`` and ``gamma(x)`` (Eq. 11-13).
        terminal: bool ``(B,)``: no bootstrap.

    Returns:
        ``(B,)`` targets; a row without available actions bootstraps 0.

    """
    masked = q_online_next.masked_fill(~next_mask, float("-inf"))
    best = masked.argmax(dim=1, keepdim=True)
    bootstrap = q_target_next.gather(1, best).squeeze(1)
    bootstrap = torch.where(next_mask.any(dim=1) & ~terminal, bootstrap, torch.zeros_like(bootstrap))
    return reward + discount * bootstrap


def clip_grad_norm(params: list[torch.Tensor], max_norm: float) -> None:
    """Scale the gradients of ``params`` (one device and dtype) so that their joint 2-norm
    is at most ``max_norm``: the operations of ``torch.nn.utils.clip_grad_norm_`` (the
    same values) without its grouping of the tensors by device and dtype, half its
    time on the small networks here.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    total = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
    torch._foreach_mul_(grads, torch.clamp(max_norm / (total + 1e-6), max=1.0))


class DQN:
    """One run's Q-network, target network and optimiser.

    Args:
        obs_dim, n_actions: Network input and output sizes.
        hidden: Hidden layer sizes.
        lr: Adam learning rate.
        huber_delta: Huber loss threshold.
        grad_clip: Gradient norm clipping (0: none).
        target_update: ``"hard"`` or ``"soft"``.
        target_update_interval: Updates between hard copies.
        tau: Polyak coefficient of soft updates.
        device: Torch device.
        seed: Initialisation seed.
        dueling: A dueling network (:class:`~deepqsq.deep.networks.DuelingQ`).
        act_with: The network :meth:`values` reads, what the run acts and is evaluated
            by (``dqn.act_with``): ``"online"``, or ``"target"``, the Polyak average of
            the online network's recent weights (with hard updates, its latest copy).
        ensemble: ``K``, the Q-networks averaged (``dqn.ensemble``; 1: one network).

    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden,
        lr: float,
        huber_delta: float,
        grad_clip: float,
        target_update: str,
        target_update_interval: int,
        tau: float,
        device: torch.device,
        seed: int,
        dueling: bool = False,
        act_with: str = "online",
        ensemble: int = 1,
    ) -> None:
        torch.manual_seed(seed)
        self.device = device
        make = lambda: (DuelingQ if dueling else MLP)(obs_dim, hidden, n_actions)  # noqa: E731
        self.q = (make() if ensemble == 1 else EnsembleQ([make() for _ in range(ensemble)])).to(device)
        self.target = copy.deepcopy(self.q).requires_grad_(False)
        self._online_params = list(self.q.parameters())
        self._adam_state: tuple | None = None
        """``(params, exp_avgs, exp_avg_sqs, steps)`` of fused Adam (:meth:`_adam_step`)."""
        self._target_params = list(self.target.parameters())
        self.opt = adam(self.q.parameters(), lr, device)
        self.loss_fn = nn.HuberLoss(delta=huber_delta)
        self.loss_each = nn.HuberLoss(delta=huber_delta, reduction="none")
        self.td_error: torch.Tensor | None = None
        """``(B,)`` ``y - Q(x, u)`` of the latest update's batch (what priorities are made of)."""
        self.grad_clip = grad_clip
        self.target_update = target_update
        self.interval = target_update_interval
        self.tau = tau
        self.updates = 0
        self.act_with = act_with

    def set_lr(self, lr: float) -> None:
        """Set the Q-network's learning rate (``dqn.lr_decay_steps``)."""
        for group in self.opt.param_groups:
            group["lr"] = lr

    def _members(self, obs: torch.Tensor) -> torch.Tensor:
        """``(K, B, U)``: each Q-network's values (``K = 1`` without an ensemble)."""
        return self.q.members(obs) if isinstance(self.q, EnsembleQ) else self.q(obs).unsqueeze(0)

    @torch.no_grad()
    def values(self, obs: torch.Tensor) -> torch.Tensor:
        """``Q(x, .)`` for a batch of network inputs, of the network ``act_with`` names."""
        return (self.target if self.act_with == "target" else self.q)(obs)

    def update(self, batch: Batch, planned: tuple[torch.Tensor, ...] | None = None) -> float:
        """One gradient step on a minibatch; returns the loss.

        Args:
            batch: Replayed transitions (the Double DQN loss; with ``batch.weight``, each
                transition's loss weighted by it).
            planned: Optional ``(obs (n, d), target (n, U), mask (n, U))``: planned values
                (:meth:`deepqsq.deep.plan.ModelPlan.batch`) whose Huber loss over the
                available actions is added.

        """
        with torch.no_grad():
            targets = double_dqn_targets(
                self.q(batch.next_obs),
                self.target(batch.next_obs),
                batch.next_mask,
                batch.reward,
                batch.discount,
                batch.terminal,
            )
            if batch.bound is not None:
                targets = torch.maximum(targets, batch.bound)
        if planned is None and not isinstance(self.q, EnsembleQ):  # one network: (B,) directly
            q = self.q(batch.obs).gather(1, batch.action.unsqueeze(1)).squeeze(1)
            self.td_error = (targets - q).detach()
        else:
            each = self._members(batch.obs)  # (K, B, U)
            q = each.gather(2, batch.action.expand(len(each), -1).unsqueeze(2)).squeeze(2)  # (K, B)
            targets = targets.expand_as(q)
            self.td_error = (targets - q).mean(dim=0).detach()
        loss = self.loss_fn(q, targets) if batch.weight is None else (batch.weight * self.loss_each(q, targets)).mean()
        if planned is not None:
            obs, target, mask = planned
            loss = loss + self.loss_fn(self._members(obs)[:, mask], target[mask].expand(len(each), -1))
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.grad_clip > 0:
            clip_grad_norm(self._online_params, self.grad_clip)
        self._adam_step()
        self.updates += 1
        if self.target_update == "soft":  # t <- (1 - tau) t + tau o, all tensors in two calls
            with torch.no_grad():
                torch._foreach_mul_(self._target_params, 1 - self.tau)
                torch._foreach_add_(self._target_params, self._online_params, alpha=self.tau)
        elif self.updates % self.interval == 0:
            self.target.load_state_dict(self.q.state_dict())
        return float(loss.detach())

    def _adam_step(self) -> None:
        """``self.opt.step()``. For fused Adam (:func:`~deepqsq.deep.networks.adam` on CPU
        and CUDA) after its first step, which creates the moment estimates, the same
        kernel with the same arguments through torch's functional ``torch.optim.adam.adam``
        on the optimiser's own state tensors: the same values without ``Optimizer.step``'s
        bookkeeping (about 40 us of a 1.4 ms update here).
        """
        opt = self.opt
        if self._adam_state is None:
            opt.step()
            group = opt.param_groups[0]
            plain = len(opt.param_groups) == 1 and group.get("fused") and not group["amsgrad"]
            if plain and not group["weight_decay"] and not group["maximize"] and not group["capturable"]:
                params = list(group["params"])
                if all(p in opt.state for p in params):
                    state = [opt.state[p] for p in params]
                    self._adam_state = (
                        params,
                        [s["exp_avg"] for s in state],
                        [s["exp_avg_sq"] for s in state],
                        [s["step"] for s in state],
                    )
            return
        from torch.optim.adam import adam as adam_update

        params, exp_avgs, exp_avg_sqs, steps = self._adam_state
        group = opt.param_groups[0]
        beta1, beta2 = group["betas"]
        with torch.no_grad():
            adam_update(
                params,
                [p.grad for p in params],
                exp_avgs,
                exp_avg_sqs,
                [],
                steps,
                fused=True,
                amsgrad=False,
                beta1=beta1,
                beta2=beta2,
                lr=group["lr"],
                weight_decay=0.0,
                eps=group["eps"],
                maximize=False,
            )

    def state_dict(self) -> dict:
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "opt": self.opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, d: dict) -> None:
        self.q.load_state_dict(d["q"])
        self.target.load_state_dict(d["target"])
        self.opt.load_state_dict(d["opt"])
        self._adam_state = None  # the loaded moments are new tensors
        self.updates = d["updates"]
