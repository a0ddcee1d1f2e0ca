"""One PPO run: its environment copies, networks, rollout, safety model and random
stream, one vector step of collection, and its checkpoint form.

Randomness, per vector step: one uniform per copy for the explorer's draw, then the
product step's draws, all from the run's own generator (which also draws the
minibatch permutations of the update). Network initialisation is seeded by the run's
seed.
"""

from __future__ import annotations

import numpy as np
import torch

from deepqsq.deep.run_state import N_ACC, VALUE, count_step, load_rows_state, rows_state
from deepqsq.errors import ConfigError
from deepqsq.learners.scoring import eq25_scores
from deepqsq.ppo.modules import torchrl_modules
from deepqsq.ppo.policy import CategoricalPolicy, masked_log_probs, value_net
from deepqsq.ppo.rollout import Rollout
from deepqsq.product.batch_env import make_batch_env
from deepqsq.product.vector import VectorProduct
from deepqsq.rng import make_generator

MAX_STATE_HEADS = 64
"""``ppo.state_heads``: the most E-LDGBA states (one policy and one value network each)."""


class PPORun:
    """The state of one run.

    Args:
        env: The made environment (copied ``ppo.n_envs`` times).
        task: The task.
        config: The configuration.
        seed: The run's seed.
        device: Where the networks live.
        explorer: Draws the actions from the policy's probabilities
            (:class:`~deepqsq.explore.explorer.Explorer`).

    Raises:
        ConfigError: Learned safety values on an environment without geometry.

    """

    def __init__(self, env, task, config, seed: int, device: torch.device, explorer) -> None:
        from torchrl.objectives import ClipPPOLoss

        p = config.ppo
        self.cfg = p
        self.device = device
        self.explorer = explorer
        self.rng = make_generator(seed)
        self.env = make_batch_env(env, task, p.n_envs)
        self.product = VectorProduct(self.env, task)
        self.box = self.product.action_dim > 0
        torch.manual_seed(seed)
        cross = self.env.feature_dim if p.cross_features else 0
        keys, fdim = None, int(self.env.feature_dim)
        if p.state_heads:
            keys = torch.as_tensor(self.product.automaton_features)
            if len(keys) > MAX_STATE_HEADS:
                raise ConfigError(
                    f"ppo.state_heads: the task's E-LDGBA has {len(keys)} states, more than the "
                    f"{MAX_STATE_HEADS} networks it allows; set ppo.state_heads=false"
                )
        if self.box:  # a Box environment action: move (squashed Gaussian) or an ε-action
            from deepqsq.ppo.gaussian import SquashedGaussianPolicy

            self.policy = SquashedGaussianPolicy(
                self.product.obs_dim,
                self.product.n_actions,
                self.product.action_dim,
                p.hidden,
                p.log_std_init,
                cross,
                keys,
                fdim,
            ).to(device)
        else:
            self.policy = CategoricalPolicy(
                self.product.obs_dim, self.product.n_actions, p.hidden, cross, keys, fdim
            ).to(device)
        self.critic = value_net(self.product.obs_dim, p.hidden, cross, keys, fdim, p.value_gain).to(device)
        self.actor, value_op = torchrl_modules(self.policy, self.critic, box=self.box)
        self.loss = ClipPPOLoss(
            self.actor,
            value_op,
            clip_epsilon=p.clip,
            entropy_coeff=p.entropy_coef,
            critic_coeff=p.value_coef,
            loss_critic_type="l2",
            normalize_advantage=p.normalize_advantage,
        )
        self.params = [*self.policy.parameters(), *self.critic.parameters()]
        self.opt = torch.optim.Adam(self.params, lr=p.lr, eps=1e-5)
        self.rollout = Rollout(
            p.rollout_steps, self.env.n, self.product.obs_dim, self.product.n_actions, self.product.action_dim
        )
        from deepqsq.deep.safety import learned_safety

        self.safety = learned_safety(self.env, config.safety, device, seed)
        self.beta = float(config.safety.beta) if config.safety.enabled else 0.0
        n = self.env.n
        self.active = np.zeros(n, dtype=bool)
        self.acc = np.zeros(N_ACC)
        self.disc = np.ones(n)
        self.violated = np.zeros(n, dtype=bool)
        self.env_steps = 0
        self.vector_steps = 0
        self.updates = 0
        self.ep = np.zeros((n, 3))
        """``train.autoreset``: each copy's running episode (product steps, env steps, reward)."""
        self.automaton_starts = float(p.automaton_starts)
        self.start_states = automaton_start_states(task)
        """``ppo.automaton_starts``: the E-LDGBA states a training start may be drawn in."""
        self.started = False
        self.last_update: dict[str, float] = {}

    # ------------------------------------------------------------ the policy
    def offset(self, env=None, generator: torch.Generator | None = None) -> np.ndarray:
        """float32 ``(n, U)``: what the learned safety values add to the logits,
        ``beta Q_s(s, a)`` for environment actions and ``beta u_s(s)`` for ε-actions
        (Eq. 25 applied to the logits, docs/ppo.md); zeros without safety values.
        """
        env = self.env if env is None else env
        n, width = env.n, self.product.n_actions
        if self.safety is None or self.beta <= 0:
            return np.zeros((n, width), dtype=np.float32)
        qs, u = self.safety.values(env, generator)
        return eq25_scores(np.zeros((n, width)), qs, u, self.beta).astype(np.float32)

    @torch.no_grad()
    def log_probs(self, obs: np.ndarray, mask: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
        """float64 ``(n, U)``: ``log pi(u | x)`` of the policy network (with ``offset``
        added to its logits; default none), ``-inf`` where ``mask`` is False.
        """
        logits = self._forward(obs, offset)[0]
        return masked_log_probs(logits, torch.as_tensor(mask, device=self.device)).double().cpu().numpy()

    def _forward(self, obs: np.ndarray, offset: np.ndarray | None) -> tuple[torch.Tensor, ...]:
        """The policy network's outputs: ``(logits,)``, or ``(logits, loc, scale)`` for Box actions."""
        o = torch.as_tensor(obs, device=self.device)
        off = torch.zeros((len(obs), self.product.n_actions), device=self.device) if offset is None else offset
        out = self.policy(o, torch.as_tensor(off, device=self.device))
        return out if isinstance(out, tuple) else (out,)

    @torch.no_grad()
    def greedy_env_action(self, obs: np.ndarray) -> np.ndarray:
        """Box actions: float ``(n, action_dim)``, the squashed mean ``tanh(mu(x))`` on the Box's scale."""
        from deepqsq.ppo.gaussian import squash

        loc = self._forward(obs, None)[1].double().cpu().numpy()
        return squash(loc, self.env.action_low, self.env.action_high)

    @torch.no_grad()
    def value(self, obs: np.ndarray) -> np.ndarray:
        """float ``(n,)``: ``V_phi(x)``."""
        return self.critic(torch.as_tensor(obs, device=self.device)).squeeze(-1).cpu().numpy()

    # ------------------------------------------------------------ collection
    def collect_step(self):
        """Advance every active copy by one product step and store it in the rollout.

        Returns:
            The :class:`~deepqsq.product.vector.VectorStep` and the rows that were active.

        """
        prod, env = self.product, self.env
        obs = prod.observe()
        mask = prod.action_mask()
        offset = self.offset()
        with torch.no_grad():
            heads = self._forward(obs, offset)
        logp = masked_log_probs(heads[0], torch.as_tensor(mask, device=self.device)).double().cpu().numpy()
        choice = self.explorer.choose(np.exp(logp), mask, self.rng.random((env.n, self.explorer.n_uniforms)))
        actions = np.maximum(choice.actions, 0)
        log_prob = np.log(np.maximum(choice.prob, 1e-38))
        extra, env_actions = {}, None
        if self.box:  # z = mu + sigma * noise from the run's stream; the env gets the squashed z
            from deepqsq.ppo.gaussian import squash, tanh_log_det

            loc, scale = (h.double().cpu().numpy() for h in heads[1:])
            noise = self.rng.standard_normal(loc.shape)
            z = loc + scale * noise
            gauss = -0.5 * noise**2 - np.log(scale) - 0.5 * np.log(2 * np.pi)
            gauss = (gauss - tanh_log_det(torch.as_tensor(z)).numpy()).sum(axis=1)
            log_prob = log_prob + np.where(actions == 0, gauss, 0.0)
            env_actions = squash(z, env.action_low, env.action_high)
            extra["env_action"] = z
        before = env.snapshot() if self.safety is not None else None
        active = self.active.copy()
        out = prod.step(actions, active, self.rng, env_actions)
        move = out.valid & ~out.epsilon
        self.rollout.add(
            obs=obs,
            next_obs=prod.observe(),
            mask=mask,
            offset=offset,
            action=actions,
            log_prob=log_prob,
            reward=out.reward,
            discount=out.discount,
            done=out.terminated | out.truncated,
            terminated=out.terminated,
            valid=active & (choice.actions >= 0),
            env_move=move & active,
            safe_next=(~env.unsafe()).astype(np.float32),
            **self._displacement(before),
            **extra,
        )
        rows = np.flatnonzero(active)
        if self.safety is not None and self.safety.observed:
            self.safety.see(env.state[rows], ~env.unsafe()[rows])
        count_step(self, out, rows, active, move[rows])
        return out, rows

    def _displacement(self, before: dict | None) -> dict[str, np.ndarray]:
        """What the safety networks learn from (:func:`deepqsq.deep.collect.displacement`)."""
        from deepqsq.deep.collect import displacement

        disp, cls = displacement(self.env, before, np.arange(self.env.n))
        return {"displacement": disp, "disp_class": cls}

    # ------------------------------------------------------------ episodes
    def reset(self, keep_going: bool = False) -> None:
        """Start an episode: every copy anew (its last stored step ends its trajectory),
        accumulators cleared; ``keep_going`` (``train.autoreset`` after the first
        episode): the copies go on, only the sums restart.
        """
        self.acc[:] = 0.0
        self.disc[:] = 1.0
        if not keep_going:
            self.restart_rows(np.arange(self.env.n))
            self.violated[:] = False
            self.started = True
        self.acc[VALUE] = float(self.value(self.product.observe()).mean())

    def restart_rows(self, rows: np.ndarray) -> None:
        """Start the copies ``rows`` anew (their trajectories in the rollout end)."""
        self.rollout.cut(rows)
        self.product.reset(rows, self.rng)
        if self.automaton_starts > 0 and len(rows) and len(self.start_states):
            self._draw_automaton_starts(rows)
        self.active[rows] = True
        self.ep[rows] = 0.0
        self.disc[rows] = 1.0
        if self.safety is not None and self.safety.observed:
            self.safety.see(self.env.state[rows], ~self.env.unsafe()[rows])

    def _draw_automaton_starts(self, rows: np.ndarray) -> None:
        """``ppo.automaton_starts``: put a share of the restarted ``rows`` in an E-LDGBA
        state ``e`` drawn uniformly from :attr:`start_states`, then read the start's
        label as the ordinary start does (``delta(e, L(s0))``, R12), shaping frontier
        included (``T_Phi0`` minus the state). Two draws per row from the run's stream
        (whether, and which).
        """
        draw = self.rng.random(len(rows)) < self.automaton_starts
        which = self.rng.integers(0, len(self.start_states), len(rows))
        chosen = rows[draw]
        if not len(chosen):
            return
        task, auto = self.product.task, self.product.auto
        e = auto.next[self.start_states[which[draw]], self.env.letters()[chosen]]
        self.product.e[chosen] = e
        if task.shaping:
            self.product.tphi[chosen] = task.shaping_initial
            self.product.tphi[chosen, e] = False

    # ------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""
        return {
            **rows_state(self),
            "policy": self.policy.state_dict(),
            "critic": self.critic.state_dict(),
            "opt": self.opt.state_dict(),
            "rollout": self.rollout.state_dict(),
            "safety": None if self.safety is None else self.safety.state_dict(),
            "active": self.active.copy(),
            "acc": self.acc.copy(),
            "disc": self.disc.copy(),
            "violated": self.violated.copy(),
            "counters": (self.env_steps, self.vector_steps, self.updates),
            "episodes": (self.ep.copy(), self.started),
        }

    def load_state_dict(self, s: dict) -> None:
        """Restore :meth:`state_dict`."""
        load_rows_state(self, s)
        self.policy.load_state_dict(s["policy"])
        self.critic.load_state_dict(s["critic"])
        self.opt.load_state_dict(s["opt"])
        self.rollout.load_state_dict(s["rollout"])
        if self.safety is not None:
            self.safety.load_state_dict(s["safety"])
        self.active[...] = s["active"]
        self.acc[...] = s["acc"]
        self.disc[...] = s["disc"]
        self.violated[...] = s["violated"]
        self.env_steps, self.vector_steps, self.updates = s["counters"]
        self.ep[...], self.started = s["episodes"]


def automaton_start_states(task) -> np.ndarray:
    """int: the E-LDGBA states reachable from the initial one through any letter or
    ε-move, without the violation sinks and the finished states (``task.done``), in
    increasing order: where ``ppo.automaton_starts`` may start a training episode.
    """
    auto = task.automaton
    seen = np.zeros(auto.n_states, dtype=bool)
    seen[auto.initial] = True
    frontier = [int(auto.initial)]
    while frontier:
        e = frontier.pop()
        succ = list(auto.next[e])
        if auto.n_eps:
            succ += [t for t in auto.eps_next[e] if t >= 0]
        for t in succ:
            if not seen[t]:
                seen[t] = True
                frontier.append(int(t))
    keep = seen & ~auto.violation & ~np.asarray(task.done, dtype=bool)
    return np.flatnonzero(keep)
