"""One deep run: its environment copies, networks, replay buffer, safety model and
random stream, and its checkpoint form.
"""

from __future__ import annotations

import numpy as np
import torch

from deepqsq.deep.bound import ReturnBound
from deepqsq.deep.dqn import DQN
from deepqsq.deep.elite import EliteReplay
from deepqsq.deep.novelty import RND
from deepqsq.deep.nstep import NStepQueue
from deepqsq.deep.plan import ModelPlan
from deepqsq.deep.replay import Batch, ReplayBuffer
from deepqsq.deep.safety import learned_safety
from deepqsq.deep.schedule import linear_schedule
from deepqsq.errors import ConfigError
from deepqsq.explore.schedules import copy_ladder
from deepqsq.product.batch_env import make_batch_env
from deepqsq.product.vector import VectorProduct
from deepqsq.rng import make_generator

N_ACC = 9
"""Per-episode accumulators of a run (totals over its copies)."""
RETURN, DISC_RETURN, STEPS, ENV_STEPS, UNSAFE, ROUNDS, ACCEPTING, VIOLATION_STEPS, VALUE = range(N_ACC)


class DeepRun:
    """The state of one run.

    Args:
        env: The made environment (copied ``dqn.n_envs`` times).
        task: The task.
        config: The configuration.
        seed: The run's seed (its generator, network initialisation and safety networks).
        device: Where the networks live.

    Raises:
        ConfigError: Learned safety values on an environment without geometry;
            planning (``agent.planning_sweeps``) without learned safety values on a grid.

    """

    OPTIONAL_PARTS = ("safety", "plan", "nstep", "bound")
    """The run's optional parts, attributes that are None when the configuration leaves
    them out; each owns its checkpoint (``state_dict`` / ``load_state_dict``), which
    :meth:`state_dict` stores under its name. A new part is an attribute named here."""

    def __init__(self, env, task, config, seed: int, device: torch.device) -> None:
        d = config.dqn
        self.rng = make_generator(seed)
        self.env = make_batch_env(env, task, d.n_envs)
        self.product = VectorProduct(self.env, task)
        self.dqn = self._network(d, device, seed)
        alpha = d.priority_alpha if d.prioritized else None
        self.buffer = ReplayBuffer(d.buffer_size, self.product.obs_dim, self.product.n_actions, alpha)
        self.beta = (d.priority_beta, d.priority_beta_steps)
        self.safety = learned_safety(self.env, config.safety, device, seed)
        self.novelty, self.q_int, self.bonus = None, None, None
        b = config.bonus
        if b.kind == "rnd":
            columns = self.env.feature_dim if b.key == "env" else None
            n_in = self.env.feature_dim if columns else self.product.obs_dim
            self.novelty = RND(n_in, d.hidden, d.lr, columns, device, seed)
            self.q_int = self._network(d, device, seed + 1)
            self.bonus = (float(b.scale), float(b.gamma), self.product.n_env_actions if columns else None)
        self.plan = None
        if config.agent.planning_sweeps:
            if self.safety is None or self.env.kind != "grid":
                raise ConfigError(
                    f"agent.planning_sweeps = {config.agent.planning_sweeps}: deep planning runs on the learned "
                    "transition network of a grid world (safety.enabled=true; safety.beta=0 keeps the safety "
                    "values out of the score); set agent.planning_sweeps=0"
                )
            from deepqsq.product.kernels import product_tables

            tables = product_tables(self.env.model, task)
            self.plan = ModelPlan(self.env, tables, self.product.n_actions, config.agent.planning_sweeps)
        self.bound = self._bound(task, d.n_step, d.elite_episodes) if d.return_bound else None
        self.elite_fraction = float(d.elite_fraction)
        spread = config.explore.copy_spread
        self.ladder = None if spread == 1 else copy_ladder(d.n_envs, spread)
        """``(n_envs,)`` factors on the scheduled ε per copy (``explore.copy_spread``), or None."""
        self.nstep = None
        if d.n_step > 1:
            self.nstep = NStepQueue(d.n_step, task.live, config.agent.counterfactual, self.bound)
        self.active = np.zeros(d.n_envs, dtype=bool)
        self.acc = np.zeros(N_ACC)
        self.disc = np.ones(d.n_envs)
        self.violated = np.zeros(d.n_envs, dtype=bool)
        self.env_steps = 0
        self.vector_steps = 0
        # train.autoreset: each copy's running episode (product steps, env steps, reward)
        self.ep = np.zeros((d.n_envs, 3))
        self.started = False
        unread = set() if self.safety is not None else {"env_move", "displacement", "disp_class", "safe_next"}
        if self.bound is None and self.novelty is None:  # the novelty value's batch copies the bound field
            unread.add("bound")
        self.buffer.leave_out(unread)  # minibatches without the fields no part reads

    def _bound(self, task, n_step: int, elite_episodes: int = 0) -> ReturnBound:
        """The episodic return bounds (``dqn.return_bound``), refused where the moves are
        known to be random: an exact model with a transition probability strictly between
        0 and 1, or the navigation world with motion noise (the returns would not bound
        ``Q*``; a random start does not matter: the bound is on the values after each
        move).
        """
        model = getattr(self.env, "model", None)
        world = getattr(self.env, "world", None)
        tol = 1e-9
        random_model = model is not None and bool(((model.prob > tol) & (model.prob < 1 - tol)).any())
        noisy_world = getattr(world, "sigma", 0.0) > 0
        if random_model or noisy_world:
            what = "exact model has random moves" if random_model else "navigation world has motion noise (sigma > 0)"
            raise ConfigError(
                f"dqn.return_bound: the environment's {what}, "
                "so an episode's return does not bound Q*; set dqn.return_bound=false"
            )
        auto = self.product.auto
        keep = n_step if n_step > 1 else 0  # n-step segments stored after their episode ended
        elite = EliteReplay(elite_episodes) if elite_episodes else None
        return ReturnBound(
            self.env.n, task.reward_table, task.discount_table, task.terminal, auto.next, keep=keep, elite=elite
        )

    def _network(self, d, device: torch.device, seed: int) -> DQN:
        """A Double DQN over this run's product with the ``dqn`` section's settings."""
        return DQN(
            self.product.obs_dim,
            self.product.n_actions,
            d.hidden,
            d.lr,
            d.huber_delta,
            d.grad_clip,
            d.target_update,
            d.target_update_interval,
            d.tau,
            device,
            seed,
            d.dueling,
            d.act_with,
            d.ensemble,
        )

    def sample(self, batch_size: int, device: torch.device) -> Batch:
        """A minibatch drawn with the run's generator: uniform from the replay buffer; with
        elite episodes kept (``dqn.elite_episodes``), ``round(batch_size *
        dqn.elite_fraction)`` of it uniform from those (:mod:`deepqsq.deep.elite`). With
        ``dqn.prioritized`` the buffer's part is drawn by priority, with importance
        weights of exponent ``beta`` at the run's environment steps; the elite part
        weighs 1 and has slot -1.
        """
        elite = None if self.bound is None else self.bound.elite
        k = round(batch_size * self.elite_fraction) if elite is not None and elite.size else 0
        beta = linear_schedule(self.beta[0], 1.0, self.env_steps, self.beta[1])
        batch = self.buffer.sample(batch_size - k, self.rng, device, beta)
        if not k:
            return batch
        extra = elite.sample(k, self.rng)
        fields = {
            name: torch.cat([getattr(batch, name), extra[name].to(device)])
            for name in extra
            if getattr(batch, name) is not None
        }
        if batch.weight is not None:
            fields["weight"] = torch.cat([batch.weight, torch.ones(k, device=device)])
            fields["slot"] = np.concatenate([batch.slot, np.full(k, -1, dtype=np.int64)])
        return Batch(**fields)

    def q(self, obs: np.ndarray) -> np.ndarray:
        """``Q`` for network inputs ``obs``: of the online network, or of the target network
        with ``dqn.act_with: target``.
        """
        return self.dqn.values(torch.as_tensor(obs, device=self.dqn.device)).cpu().numpy()

    def scores(self, obs: np.ndarray, s: np.ndarray | None = None, e: np.ndarray | None = None) -> np.ndarray:
        """The values the run acts by and is evaluated by at network inputs ``obs`` of the
        product states ``(s, e)`` (default: the run's own copies): the network's ``Q``;
        with a plan (``agent.planning_sweeps``), the planned values on the cells entered.
        """
        q = self.q(obs)
        if self.plan is None or not self.plan.ready:
            return q
        if s is None:
            s, e = self.env.state, self.product.e
        q = q.astype(np.float64)
        known = self.plan.known[s]
        q[known] = self.plan.q[s[known], e[known]]
        return q

    def q_intrinsic(self, obs: np.ndarray) -> np.ndarray:
        """``Q_int`` of the novelty value for network inputs ``obs`` (``bonus.kind: rnd``)."""
        return self.q_int.values(torch.as_tensor(obs, device=self.q_int.device)).cpu().numpy()

    def reset(self, keep_going: bool = False) -> None:
        """Start an episode: every copy anew, accumulators cleared. ``keep_going``
        (``train.autoreset`` after the first episode): the copies go on where they are
        (each restarts by itself when its own episode ends); only the sums restart.
        """
        self.acc[:] = 0.0
        self.disc[:] = 1.0
        if not keep_going:
            if self.nstep is not None:
                self.nstep.flush(self.buffer, self.product)
            self.restart_rows(np.arange(self.env.n))
            self.violated[:] = False
            self.started = True
        q = self.scores(self.product.observe())
        self.acc[VALUE] = float(np.where(self.product.action_mask(), q, -np.inf).max(axis=1).mean())

    def restart_rows(self, rows: np.ndarray) -> None:
        """Start the copies ``rows`` anew (a fresh start state; their episode sums at 0);
        with ``dqn.return_bound`` their finished episodes' bounds are written.
        """
        if self.bound is not None:
            self.bound.end(self.buffer, rows)
        self.product.reset(rows, self.rng)
        self.active[rows] = True
        self.ep[rows] = 0.0
        self.disc[rows] = 1.0
        if self.plan is not None:
            self.plan.see(self.env.state[rows])
        if self.safety is not None and self.safety.observed:
            self.safety.see(self.env.state[rows], ~self.env.unsafe()[rows])

    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""
        return {
            **rows_state(self),
            "dqn": self.dqn.state_dict(),
            "buffer": self.buffer.state_dict(),
            **{name: _state(getattr(self, name)) for name in self.OPTIONAL_PARTS},
            "novelty": None if self.novelty is None else (self.novelty.state_dict(), self.q_int.state_dict()),
            "active": self.active.copy(),
            "acc": self.acc.copy(),
            "disc": self.disc.copy(),
            "violated": self.violated.copy(),
            "counters": (self.env_steps, self.vector_steps),
            "episodes": (self.ep.copy(), self.started),
        }

    def load_state_dict(self, s: dict) -> None:
        """Restore :meth:`state_dict`."""
        load_rows_state(self, s)
        self.dqn.load_state_dict(s["dqn"])
        if s["buffer"] is not None:  # None: a saved model (deepqsq.agents), whose replay buffer is left out
            self.buffer.load_state_dict(s["buffer"])
        for name in self.OPTIONAL_PARTS:
            part = getattr(self, name)
            if part is not None and s.get(name) is not None:
                part.load_state_dict(s[name])
        if self.novelty is not None:
            self.novelty.load_state_dict(s["novelty"][0])
            self.q_int.load_state_dict(s["novelty"][1])
        self.active[...] = s["active"]
        self.acc[...] = s["acc"]
        self.disc[...] = s["disc"]
        self.violated[...] = s["violated"]
        self.env_steps, self.vector_steps = s["counters"]
        self.ep[...], self.started = s.get("episodes", (0.0, True))


def _state(part) -> dict | None:
    return None if part is None else part.state_dict()


def rows_state(run) -> dict:
    """The checkpoint of a deep run's rows (any deep learner): its random stream, its
    environment copies and the product's automaton states (with shaping's ``T_Phi``).
    """
    return {
        "rng": run.rng.bit_generator.state,
        "env": run.env.snapshot(),
        "e": run.product.e.copy(),
        "tphi": run.product.tphi.copy(),
    }


def load_rows_state(run, s: dict) -> None:
    """Restore :func:`rows_state` (``env`` None: a saved model, whose copies start afresh)."""
    run.rng.bit_generator.state = s["rng"]
    if s["env"] is not None:
        run.env.restore(s["env"])
    run.product.e[...] = s["e"]
    run.product.tphi[...] = s["tphi"]


def count_step(run, out, rows: np.ndarray, active: np.ndarray, move: np.ndarray) -> None:
    """Add one vector step to a deep run's episode metrics (totals over its copies):
    the accumulators ``acc``, the running discount, the violation and activity flags
    and the step counters; any deep run (DQN's, PPO's) has them.
    """
    acc = run.acc
    acc[RETURN] += out.reward[rows].sum()
    acc[DISC_RETURN] += (run.disc[rows] * out.reward[rows]).sum()
    run.disc[rows] *= out.discount[rows]
    acc[STEPS] += len(rows)
    acc[ENV_STEPS] += int(move.sum())
    acc[UNSAFE] += int(out.unsafe.sum())
    acc[ROUNDS] += int(out.round_completed.sum())
    acc[ACCEPTING] += int(out.accepting.sum())
    acc[VIOLATION_STEPS] += int((out.violated & active).sum())
    run.violated = out.violated.copy()
    run.active &= ~(out.terminated | out.truncated)
    run.env_steps += int(move.sum())
    run.vector_steps += 1


def episode_stats(runs: list[DeepRun], explore: float) -> dict[str, np.ndarray]:
    """The metrics of the finished episode, one entry per run (totals over its copies;
    ``value_start`` is the mean over copies).
    """
    acc = np.stack([r.acc for r in runs])
    n = len(runs)
    return {
        "copies": np.array([r.env.n for r in runs], dtype=np.int64),
        "return": acc[:, RETURN],
        "discounted_return": acc[:, DISC_RETURN],
        "steps": acc[:, STEPS].astype(np.int64),
        "env_steps": acc[:, ENV_STEPS].astype(np.int64),
        "unsafe_visits": acc[:, UNSAFE].astype(np.int64),
        "rounds": acc[:, ROUNDS].astype(np.int64),
        "accepting": acc[:, ACCEPTING].astype(np.int64),
        "violated": np.array([int(r.violated.sum()) for r in runs]),
        "violation_steps": acc[:, VIOLATION_STEPS].astype(np.int64),
        "value_start": acc[:, VALUE],
        "explore": np.full(n, explore),
    }
