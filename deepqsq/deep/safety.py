"""Learned safety values (Eq. 22-23): a transition network and a safety network.

The agent's own transitions train two networks:

* ``u(s)``: the probability that a state is safe, by binary cross-entropy on the
  safety status observed in the states entered (Eq. 17; under noisy labels the
  cross-entropy minimiser is Eq. 21's running average);
* ``P̄(s' | s, a)``: on grids a categorical over the 5 displacements stay, up, down,
  left, right; on continuous states a Gaussian mixture over the displacement.

``Q_s(s, a) = E_{s' ~ P̄(. | s, a)} u(s')`` (Eq. 23 in the one-step form of docs/paper.md
R2): an exact sum over displacements on grids, ``samples`` draws on
continuous states. ``V_s(s) = min_a Q_s(s, a)`` (Eq. 22). On grids the values of all
states are tabulated after every ``refresh_interval`` updates; on continuous states
they are computed for the current positions at each step.

With ``observed`` (``safety.observed``, grids) the tables take, for every cell the run
has entered, the running average of the safety statuses seen there (:meth:`see`;
Eq. 17 for deterministic labels) in place of ``u``; the network answers only for the
cells never entered.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from deepqsq.deep.networks import CategoricalTransition, MixtureTransition, SafetyNet, adam
from deepqsq.deep.replay import Batch
from deepqsq.product.batch_env import STAY_UP_DOWN_LEFT_RIGHT
from deepqsq.safety.base import SafetyTables


class LearnedSafety:
    """One run's safety networks.

    Args:
        env: The run's batched environment (``kind`` grid or continuous).
        hidden: Hidden sizes of both networks.
        lr: Adam learning rate.
        components: Mixture components (continuous).
        samples: Samples per ``Q_s`` estimate (continuous).
        refresh_interval: Updates between table refreshes (grid).
        device: Torch device; seed: initialisation and sampling seed.
        observed: Grids: the observed status of the cells entered replaces ``u`` there.

    """

    def __init__(
        self,
        env,
        hidden,
        lr: float,
        components: int,
        samples: int,
        refresh_interval: int,
        device,
        seed: int,
        observed: bool = False,
    ):
        torch.manual_seed(seed + 7919)
        self.env = env
        self.kind = env.kind
        self.device = device
        d, a = env.feature_dim, env.n_actions
        self.u = SafetyNet(d, hidden).to(device)
        if self.kind == "grid":
            self.p = CategoricalTransition(d, a, hidden, len(STAY_UP_DOWN_LEFT_RIGHT)).to(device)
        else:
            self.p = MixtureTransition(d, a, hidden, components).to(device)
        self.opt = adam([*self.u.parameters(), *self.p.parameters()], lr, device)
        self.samples = samples
        self.refresh_interval = refresh_interval
        self.generator = torch.Generator().manual_seed(seed + 104729)
        self.updates = 0
        self.trained = False
        if self.kind == "grid":
            self.qs_table = np.zeros((env.table.shape[0], a))
            self.u_table = np.zeros(env.table.shape[0])
        self.observed = bool(observed)
        if self.observed:
            n_s = env.table.shape[0]
            self.visits = np.zeros(n_s, dtype=np.int64)
            self.safe_visits = np.zeros(n_s, dtype=np.int64)

    def see(self, states: np.ndarray, safe: np.ndarray) -> None:
        """Count the cells entered and their safety status (``observed`` only).

        Args:
            states: int ``(m,)``: cells entered (repeats count once each).
            safe: bool ``(m,)``: their status as the environment reports it.

        """
        if self.observed:
            np.add.at(self.visits, states, 1)
            np.add.at(self.safe_visits, states, safe.astype(np.int64))

    def update(self, batch: Batch) -> float:
        """One gradient step on the environment moves of a minibatch."""
        moves = batch.env_move
        if not bool(moves.any()):
            return 0.0
        d = self.env.feature_dim
        s = batch.obs[moves, :d]
        s1 = batch.next_obs[moves, :d]
        a = batch.action[moves]
        loss = nn.functional.binary_cross_entropy_with_logits(self.u.logit(s1), batch.safe_next[moves])
        if self.kind == "grid":
            loss = loss + nn.functional.cross_entropy(self.p.logits(s, a), batch.disp_class[moves])
        else:
            loss = loss + self.p.nll(s, a, batch.displacement[moves])
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        self.trained = True
        if self.kind == "grid" and self.updates % self.refresh_interval == 0:
            self.refresh()
        return float(loss.detach())

    def tables(self) -> SafetyTables:
        """The :class:`~deepqsq.safety.base.SafetyModel` view (grids): the values of
        every state from the networks as they are now (0 before training, as
        Algorithm 1 initialises them); the tables the agent acts with are unchanged.
        ``V_s`` is Eq. 19 with the learned transition probabilities,
        ``min_a Q_s(s, a)`` over the available actions.
        """
        if not self.trained:
            n_s, n_a = self.qs_table.shape
            return SafetyTables(us=np.zeros(n_s), vs=np.zeros(n_s), qs=np.zeros((n_s, n_a)))
        u, qs = self._grid_values()
        vs = np.where(self.env.model.available, qs, np.inf).min(axis=1)
        return SafetyTables(us=u, vs=np.where(np.isfinite(vs), vs, 0.0), qs=qs)

    @torch.no_grad()
    def _grid_values(self) -> tuple[np.ndarray, np.ndarray]:
        """``(u (S,), Q_s (S, A))`` of every grid state from the networks as they are now
        (exact sum over displacements).
        """
        u = self.u(torch.as_tensor(self.env.table, device=self.device)).cpu().numpy()
        if self.observed:
            seen = self.visits > 0
            u = u.astype(np.float64)
            u[seen] = self.safe_visits[seen] / self.visits[seen]
        return u, (self.transition_probs() * u[self.env.neighbour][:, None, :]).sum(axis=-1)

    @torch.no_grad()
    def transition_probs(self) -> np.ndarray:
        """float32 ``(S, A, 5)``: ``P̄(d | s, a)`` of every grid state and action, the
        displacements in the order of ``env.neighbour``.
        """
        table = torch.as_tensor(self.env.table, device=self.device)
        n_s, n_a = self.qs_table.shape
        x = table.repeat_interleave(n_a, dim=0)
        a = torch.arange(n_a, device=self.device).repeat(n_s)
        return self.p(x, a).cpu().numpy().reshape(n_s, n_a, -1)

    def refresh(self) -> None:
        """Recompute the tables the agent acts with (every ``refresh_interval`` updates)."""
        self.u_table, self.qs_table = self._grid_values()

    @torch.no_grad()
    def values(self, env=None, generator: torch.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(Q_s (n, A), u (n,))`` for the current rows of ``env`` (the run's own by
        default; any batch of the same environment works), 0 before training, as
        Algorithm 1 initialises them.

        ``generator`` draws the samples of the continuous form (default: the run's own
        stream; an evaluation passes its own so that it does not change training).
        """
        env = self.env if env is None else env
        generator = self.generator if generator is None else generator
        if not self.trained:
            return np.zeros((env.n, env.n_actions)), np.zeros(env.n)
        if self.kind == "grid":
            return self.qs_table[env.state], self.u_table[env.state]
        pos = torch.as_tensor(env.features(), device=self.device)
        n, k = pos.shape[0], env.n_actions
        x = pos.repeat_interleave(k, dim=0)
        a = torch.arange(k, device=self.device).repeat(n)
        delta = self.p.sample(x, a, self.samples, generator)  # (M, n*k, 2)
        nxt = (x.unsqueeze(0) + delta).clamp(0.0, 1.0)
        qs = self.u(nxt).mean(0).reshape(n, k).cpu().numpy()
        return qs, self.u(pos).cpu().numpy()

    def state_dict(self) -> dict:
        out = {
            "u": self.u.state_dict(),
            "p": self.p.state_dict(),
            "opt": self.opt.state_dict(),
            "updates": self.updates,
            "trained": self.trained,
            "generator": self.generator.get_state(),
        }
        if self.kind == "grid":
            out["tables"] = (self.qs_table.copy(), self.u_table.copy())
        if self.observed:
            out["status"] = (self.visits.copy(), self.safe_visits.copy())
        return out

    def load_state_dict(self, d: dict) -> None:
        self.u.load_state_dict(d["u"])
        self.p.load_state_dict(d["p"])
        self.opt.load_state_dict(d["opt"])
        self.updates, self.trained = d["updates"], d["trained"]
        self.generator.set_state(d["generator"])
        if self.kind == "grid":
            self.qs_table, self.u_table = (t.copy() for t in d["tables"])
        if self.observed:
            self.visits, self.safe_visits = (t.copy() for t in d["status"])


def learned_safety(env, safety_config, device, seed: int) -> LearnedSafety | None:
    """A run's learned safety values from the ``safety`` section (None when disabled), for
    every deep learner (DQN, PPO).

    Raises:
        ConfigError: On an environment without the geometry they need.

    """
    from deepqsq.errors import ConfigError

    sc = safety_config
    if not sc.enabled:
        return None
    if env.kind not in ("grid", "continuous"):
        raise ConfigError(
            "safety.enabled: learned safety values need a grid or the navigation world "
            f"(this environment is {env.kind!r}); set safety.enabled=false"
        )
    if sc.observed and env.kind != "grid":
        raise ConfigError(
            "safety.observed: observed safety statuses are kept per cell of a grid world "
            f"(this environment is {env.kind!r}); set safety.observed=false"
        )
    return LearnedSafety(
        env,
        sc.network_hidden,
        sc.network_lr,
        sc.mixture_components,
        sc.samples,
        sc.refresh_interval,
        device,
        seed,
        observed=sc.observed,
    )
