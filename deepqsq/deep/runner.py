"""The deep learner as a :class:`~deepqsq.training.trainer.Runner`: DQN over the product.

Each run owns ``n_envs`` copies of the environment (a :class:`BatchEnv` inside a
:class:`VectorProduct`), a :class:`~deepqsq.deep.dqn.DQN`, a replay buffer, optional
:class:`~deepqsq.deep.safety.LearnedSafety` and its own random generator. The
trainer drives all runs through episodes of ``steps_per_episode`` vector steps, like
the tabular runner: all copies reset together at an episode start, a copy that
terminates waits for the next episode.

Per vector step of a run: the network input of every copy; ``Q`` from the online
network; ``scores = Q + beta Q_s`` (learned ``Q_s``; an ε-action keeps the state, so
its safety value is ``u(s)``); the selector (ε-greedy, Boltzmann or quantum, the same
compiled ``select_batch`` the tabular kernel uses); the product step; the
transitions into the replay (with ``counterfactual`` also every environment move
relabelled with every other live automaton state, and every ε-move those states
offer); every ``train_freq`` steps, ``gradient_steps`` Double DQN updates and safety
network updates.
"""

from __future__ import annotations

import numpy as np
import torch

from deepqsq.deep.batch_env import make_batch_env
from deepqsq.deep.dqn import DQN
from deepqsq.deep.replay import ReplayBuffer
from deepqsq.deep.safety import LearnedSafety
from deepqsq.deep.vector_product import VectorProduct
from deepqsq.explore.selectors import Selector, select_batch
from deepqsq.rng import make_generator

N_ACC = 9
RETURN, DISC_RETURN, STEPS, ENV_STEPS, UNSAFE, ROUNDS, ACCEPTING, VIOLATION_STEPS, VALUE = range(N_ACC)


class _Run:
    """The state of one run."""

    def __init__(self, env, task, config, seed: int, device: torch.device) -> None:
        d = config.dqn
        self.rng = make_generator(seed)
        self.env = make_batch_env(env, task, d.n_envs)
        self.product = VectorProduct(self.env, task)
        self.dqn = DQN(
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
        )
        self.buffer = ReplayBuffer(d.buffer_size, self.product.obs_dim, self.product.n_actions)
        sc = config.safety
        self.safety = None
        if sc.enabled and self.env.kind not in ("grid", "continuous"):
            from deepqsq.errors import ConfigError

            raise ConfigError(
                "safety.enabled: learned safety values need a grid or the navigation world "
                f"(this environment is {self.env.kind!r}); set safety.enabled=false"
            )
        if sc.enabled:
            self.safety = LearnedSafety(
                self.env,
                sc.network_hidden,
                sc.network_lr,
                sc.mixture_components,
                sc.samples,
                sc.refresh_interval,
                device,
                seed,
            )
        self.active = np.zeros(d.n_envs, dtype=bool)
        self.acc = np.zeros(N_ACC)
        self.disc = np.ones(d.n_envs)
        self.violated = np.zeros(d.n_envs, dtype=bool)
        self.env_steps = 0
        self.vector_steps = 0


class DQNRunner:
    """Double DQN (optionally with learned safety values) for ``runs`` independent runs.

    Args:
        env: The made environment (its batched version is built per run).
        task: The task.
        config: The configuration.
        selector: The action selector.

    """

    def __init__(self, env, task, config, selector: Selector) -> None:
        self.task, self.config, self.selector = task, config, selector
        self.runs = config.train.runs
        self.device = _device(config.dqn.device)
        from deepqsq.contract import describe

        self.model = describe(env).model
        self.beta = config.safety.beta if config.safety.enabled else 0.0
        self.state = [_Run(env, task, config, config.train.seed + r, self.device) for r in range(self.runs)]
        self.n_actions = self.state[0].product.n_actions
        self._param = selector.parameter(1)
        self._table = selector.table(self._param, self.n_actions)
        auto = task.automaton
        self.live_e = np.flatnonzero(~auto.sink)

    # ------------------------------------------------------------ protocol
    def warm_up(self) -> None:
        """Compile the selector kernel."""
        select_batch(
            self.selector.kind,
            0.0,
            np.zeros((1, self.n_actions)),
            np.ones((1, self.n_actions), dtype=bool),
            np.zeros((1, 2)),
            self._table,
        )

    def begin_episode(self, episode: int) -> None:
        self._param = self.selector.parameter(episode)
        self._table = self.selector.table(self._param, self.n_actions)
        for run in self.state:
            rows = np.arange(run.env.n)
            run.product.reset(rows, run.rng)
            run.active[:] = True
            run.acc[:] = 0.0
            run.disc[:] = 1.0
            run.violated[:] = False
            q = self._q(run, run.product.observe())
            run.acc[VALUE] = float(np.where(run.product.action_mask(), q, -np.inf).max(axis=1).mean())

    def advance(self, steps: int) -> None:
        for _ in range(steps):
            for run in self.state:
                self._step(run)

    def end_episode(self) -> dict[str, np.ndarray]:
        acc = np.stack([r.acc for r in self.state])
        return {
            "copies": np.full(self.runs, self.config.dqn.n_envs, dtype=np.int64),
            "return": acc[:, RETURN],
            "discounted_return": acc[:, DISC_RETURN],
            "steps": acc[:, STEPS].astype(np.int64),
            "env_steps": acc[:, ENV_STEPS].astype(np.int64),
            "unsafe_visits": acc[:, UNSAFE].astype(np.int64),
            "rounds": acc[:, ROUNDS].astype(np.int64),
            "accepting": acc[:, ACCEPTING].astype(np.int64),
            "violated": np.array([int(r.violated.sum()) for r in self.state]),
            "violation_steps": acc[:, VIOLATION_STEPS].astype(np.int64),
            "value_start": acc[:, VALUE],
            "explore": np.full(self.runs, self._param),
        }

    # ------------------------------------------------------------- a step
    def _q(self, run: _Run, obs: np.ndarray) -> np.ndarray:
        return run.dqn.values(torch.as_tensor(obs, device=self.device)).cpu().numpy()

    def _step(self, run: _Run) -> None:
        prod, env, cfg = run.product, run.env, self.config.dqn
        obs = prod.observe()
        mask = prod.action_mask()
        scores = self._q(run, obs)
        if run.safety is not None and self.beta > 0:
            qs, u = run.safety.values()
            n_eps = prod.n_actions - prod.n_env_actions
            scores = scores + self.beta * np.concatenate([qs, np.repeat(u[:, None], n_eps, axis=1)], axis=1)
        uniforms = run.rng.random((env.n, 2))
        actions = select_batch(self.selector.kind, self._param, scores, mask, uniforms, self._table)
        e0 = prod.e.copy()
        before = env.snapshot() if env.kind in ("grid", "continuous") else None
        feats0 = env.features().copy()
        active = run.active.copy()
        out = prod.step(actions, active, run.rng)
        next_obs = prod.observe()
        next_mask = prod.action_mask()
        rows = np.flatnonzero(active)
        move = out.valid & ~out.epsilon
        disp, disp_class = self._displacement(env, before, rows)
        self._store(
            run, obs[rows], actions[rows], out, rows, next_obs[rows], next_mask[rows], move[rows], disp, disp_class
        )
        if cfg.counterfactual:
            self._store_counterfactual(run, feats0, e0, actions, rows, move, disp, disp_class)
        # Metrics.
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
        # learning_starts counts environment steps (all copies), not stored transitions:
        # with counterfactual replay the buffer fills several times faster.
        ready = run.env_steps >= cfg.learning_starts and run.buffer.size >= cfg.batch_size
        if ready and run.vector_steps % cfg.train_freq == 0:
            for _ in range(cfg.gradient_steps):
                batch = run.buffer.sample(cfg.batch_size, run.rng, self.device)
                run.dqn.update(batch)
                if run.safety is not None:
                    run.safety.update(batch)

    def _displacement(self, env, before: dict, rows: np.ndarray):
        if env.kind == "grid":
            return None, env.displacement_class(before["state"][rows], env.state[rows])
        if env.kind == "continuous":
            return (env.pos[rows] - before["pos"][rows]).astype(np.float32), None
        return None, None

    def _store(self, run, obs, actions, out, rows, next_obs, next_mask, move, disp, disp_class) -> None:
        m = len(rows)
        run.buffer.add(
            obs=obs,
            action=actions,
            reward=out.reward[rows],
            discount=out.discount[rows],
            next_obs=next_obs,
            next_mask=next_mask,
            terminal=out.terminated[rows],
            env_move=move,
            displacement=np.zeros((m, 2), np.float32) if disp is None else disp,
            disp_class=np.zeros(m, np.int64) if disp_class is None else disp_class,
            safe_next=(~run.env.unsafe()[rows]).astype(np.float32),
        )

    def _store_counterfactual(self, run, feats0, e0, actions, rows, move, disp, disp_class) -> None:
        """Every environment move, relabelled with every other live automaton state, and
        the ε-moves those states offer in the state entered.
        """
        prod, task, auto = run.product, self.task, self.task.automaton
        moved = rows[move[rows]]
        if len(moved):
            live = self.live_e
            k = len(live)
            r = np.repeat(moved, k)
            e_c = np.tile(live, len(moved))
            keep = e_c != e0[r]
            r, e_c = r[keep], e_c[keep]
            letters = run.env.letters()[r]
            e1 = auto.next[e_c, letters]
            feats1 = run.env.features()[r]
            env_avail = run.env.available()[r]
            run.buffer.add(
                obs=prod.observe(e_c, feats0[r]),
                action=actions[r],
                reward=task.reward_table[e_c, letters],
                discount=task.discount_table[e_c, letters],
                next_obs=prod.observe(e1, feats1),
                next_mask=np.concatenate([env_avail, auto.eps_available[e1]], axis=1),
                terminal=auto.sink[e1] & task.terminate_on_sink,
                env_move=np.zeros(len(r), dtype=bool),  # the safety networks see each move once
                displacement=np.zeros((len(r), 2), np.float32),
                disp_class=np.zeros(len(r), np.int64),
                safe_next=np.ones(len(r), np.float32),
            )
        if auto.n_eps:
            feats = run.env.features()
            env_avail = run.env.available()
            ee, kk = np.nonzero(auto.eps_next[self.live_e] >= 0)
            if len(ee) and len(rows):
                r = np.repeat(rows, len(ee))
                e_c = np.tile(self.live_e[ee], len(rows))
                k = np.tile(kk, len(rows))
                e1 = auto.eps_next[e_c, k]
                run.buffer.add(
                    obs=prod.observe(e_c, feats[r]),
                    action=prod.n_env_actions + k,
                    reward=np.zeros(len(r)),
                    discount=np.full(len(r), task.gamma_F),
                    next_obs=prod.observe(e1, feats[r]),
                    next_mask=np.concatenate([env_avail[r], auto.eps_available[e1]], axis=1),
                    terminal=np.zeros(len(r), dtype=bool),
                    env_move=np.zeros(len(r), dtype=bool),
                    displacement=np.zeros((len(r), 2), np.float32),
                    disp_class=np.zeros(len(r), np.int64),
                    safe_next=np.ones(len(r), np.float32),
                )

    # ---------------------------------------------------------- evaluation
    def _product_obs(self, product) -> tuple[np.ndarray, np.ndarray]:
        run = self.state[0]
        live = product.env_state >= 0
        s = np.where(live, product.env_state, 0)
        obs = run.product.observe(product.eldgba, run.env.table[s])
        mask = np.concatenate([self.model.available[s], self.task.automaton.eps_available[product.eldgba]], axis=1)
        return obs, mask & live[:, None]

    def greedy_policy(self, product, safe: bool = False) -> np.ndarray:
        """float ``(R, n_product, U)``: each run's greedy policy (ties within 1e-7 split);
        ``safe``: by ``Q + beta Q_s`` with the learned safety values (grids).
        """
        obs, mask = self._product_obs(product)
        live = product.env_state >= 0
        s = np.where(live, product.env_state, 0)
        out = []
        for run in self.state:
            q = self._q(run, obs)
            if safe and run.safety is not None and run.safety.kind == "grid" and run.safety.trained:
                u_tab, qs_tab = run.safety.tables()  # the networks now, without touching training's tables
                n_eps = q.shape[1] - self.model.n_actions
                qs = np.concatenate([qs_tab[s], np.repeat(u_tab[s][:, None], n_eps, axis=1)], axis=1)
                q = q + self.beta * qs
            scores = np.where(mask, q, -np.inf)
            best = scores.max(axis=1, keepdims=True)
            ties = mask & (scores >= best - 1e-7)
            out.append(np.where(ties.any(axis=1, keepdims=True), ties / np.maximum(ties.sum(1, keepdims=True), 1), 0.0))
        return np.stack(out)

    def state_values(self) -> np.ndarray:
        """float ``(R, S, E)``: ``max_u Q(s, e, u)`` (model environments)."""
        n_s, n_e = self.model.n_states, self.task.automaton.n_states
        run0 = self.state[0]
        s = np.repeat(np.arange(n_s), n_e)
        e = np.tile(np.arange(n_e), n_s)
        obs = run0.product.observe(e, run0.env.table[s])
        mask = np.concatenate([self.model.available[s], self.task.automaton.eps_available[e]], axis=1)
        vals = [np.where(mask, self._q(run, obs), -np.inf).max(axis=1).reshape(n_s, n_e) for run in self.state]
        return np.stack(vals)

    def monte_carlo(self, episodes: int, horizon: int, seed: int = 12345, safe: bool = False) -> list[dict]:
        """Per run: greedy rollouts of ``horizon`` steps from the start distribution.

        ``safe``: act by ``argmax Q + beta Q_s`` with the learned safety values (the
        policy the agent follows once exploration ends) instead of ``argmax Q``.
        """
        results = []
        for run in self.state:
            use_safety = safe and run.safety is not None and self.beta > 0
            samples = torch.Generator().manual_seed(seed)  # not the run's stream: evaluating must not change training
            env = run.env.resized(episodes)
            prod = VectorProduct(env, self.task)
            rng = make_generator(seed)
            rows = np.arange(episodes)
            prod.reset(rows, rng)
            violated = np.zeros(episodes, dtype=bool)
            rounds = np.zeros(episodes)
            round_first = np.zeros(episodes, dtype=bool)
            unsafe = np.zeros(episodes)
            active = np.ones(episodes, dtype=bool)
            for _ in range(horizon):
                q = self._q(run, prod.observe())
                if use_safety:
                    qs, u = run.safety.values(env, samples)
                    n_eps = q.shape[1] - qs.shape[1]
                    q = q + self.beta * np.concatenate([qs, np.repeat(u[:, None], n_eps, axis=1)], axis=1)
                mask = prod.action_mask()
                actions = np.argmax(np.where(mask, q, -np.inf), axis=1)
                out = prod.step(actions, active, rng)
                round_first |= out.round_completed & ~violated
                violated |= out.violated
                rounds += out.round_completed
                unsafe += out.unsafe
                active &= ~(out.terminated | out.truncated)
            results.append(
                {
                    "episodes": episodes,
                    "horizon": horizon,
                    "p_no_violation": _wilson(int((~violated).sum()), episodes),
                    "p_round_before_violation": _wilson(int(round_first.sum()), episodes),
                    "mean_rounds": float(rounds.mean()),
                    "mean_unsafe_visits": float(unsafe.mean()),
                }
            )
        return results

    def greedy_table(self) -> np.ndarray:
        """int ``(S, E)``: run 0's greedy product action per product pair (model envs)."""
        n_s, n_e = self.model.n_states, self.task.automaton.n_states
        run0 = self.state[0]
        s = np.repeat(np.arange(n_s), n_e)
        e = np.tile(np.arange(n_e), n_s)
        mask = np.concatenate([self.model.available[s], self.task.automaton.eps_available[e]], axis=1)
        q = self._q(run0, run0.product.observe(e, run0.env.table[s]))
        return np.argmax(np.where(mask, q, -np.inf), axis=1).reshape(n_s, n_e)

    def safety_tables(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Run 0's ``(V_s, max_a Q_s)`` per grid state from the learned networks."""
        safety = self.state[0].safety
        if safety is None or safety.kind != "grid" or not safety.trained:
            return None
        _, qs = safety.tables()
        avail = self.model.available
        return np.where(avail, qs, np.inf).min(axis=1), np.where(avail, qs, -np.inf).max(axis=1)

    def greedy_trajectory(self, run: int, start: int, steps: int, seed: int = 0) -> np.ndarray:
        """Env states visited by a run's greedy policy from ``start`` (-2 - s marks an ε-move)."""
        r = self.state[run]
        env = r.env.resized(1)
        prod = VectorProduct(env, self.task)
        rng = make_generator(seed)
        prod.reset(np.arange(1), rng)
        env.state[0] = start
        prod.e[0] = self.task.automaton.next[self.task.automaton.initial, env.letters()[0]]
        out = [start]
        for _ in range(steps):
            q = self._q(r, prod.observe())
            a = np.argmax(np.where(prod.action_mask(), q, -np.inf), axis=1)
            step = prod.step(a, np.ones(1, dtype=bool), rng)
            out.append(int(env.state[0]) if not step.epsilon[0] else -2 - int(env.state[0]))
        return np.array(out)

    # ---------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        return {
            "param": self._param,
            "runs": [
                {
                    "rng": r.rng.bit_generator.state,
                    "env": r.env.snapshot(),
                    "e": r.product.e.copy(),
                    "tphi": r.product.tphi.copy(),
                    "dqn": r.dqn.state_dict(),
                    "buffer": r.buffer.state_dict(),
                    "safety": None if r.safety is None else r.safety.state_dict(),
                    "active": r.active.copy(),
                    "acc": r.acc.copy(),
                    "disc": r.disc.copy(),
                    "violated": r.violated.copy(),
                    "counters": (r.env_steps, r.vector_steps),
                }
                for r in self.state
            ],
        }

    def load_state_dict(self, d: dict) -> None:
        self._param = d["param"]
        self._table = self.selector.table(self._param, self.n_actions)
        for r, s in zip(self.state, d["runs"], strict=True):
            r.rng.bit_generator.state = s["rng"]
            r.env.restore(s["env"])
            r.product.e[...] = s["e"]
            r.product.tphi[...] = s["tphi"]
            r.dqn.load_state_dict(s["dqn"])
            r.buffer.load_state_dict(s["buffer"])
            if r.safety is not None:
                r.safety.load_state_dict(s["safety"])
            r.active[...] = s["active"]
            r.acc[...] = s["acc"]
            r.disc[...] = s["disc"]
            r.violated[...] = s["violated"]
            r.env_steps, r.vector_steps = s["counters"]


def _wilson(successes: int, n: int, z: float = 1.96) -> dict:
    """A proportion with its Wilson 95% confidence interval."""
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return {"estimate": p, "low": max(0.0, centre - half), "high": min(1.0, centre + half)}


def _device(name: str) -> torch.device:
    import warnings

    from deepqsq.errors import ConfigError

    if name == "cpu":
        return torch.device("cpu")
    available = torch.cuda.is_available()
    if name == "cuda":
        if not available:
            raise ConfigError("dqn.device = cuda, but torch finds no CUDA device (use cpu, or auto to fall back)")
        return torch.device("cuda")
    if not available:
        warnings.warn("dqn.device = auto: no CUDA device, training on the CPU", stacklevel=2)
        return torch.device("cpu")
    return torch.device("cuda")
