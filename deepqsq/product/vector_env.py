"""The product of Definition 4 for many runs as a gymnasium ``VectorEnv``.

``ProductVectorEnv(env, task, num_envs)`` steps ``num_envs`` copies of an environment in
lockstep with the task's E-LDGBA, as arrays: it is the public face of
:class:`~deepqsq.product.vector.VectorProduct`, the one batched product, which the deep
learners (DQN, PPO) step directly; the single-run wrapper
:class:`~deepqsq.product.env.ProductEnv` follows the same law
(:mod:`deepqsq.product.law`).

* Observations: float32 ``(num_envs, obs_dim)``, each row the network input
  ``[env features, one_hot(q), frontier bits]`` (the environment's features are its
  flattened observation, or for the grid worlds their ``batched`` features).
* Actions: int ``(num_envs,)`` over ``Discrete(A + n_eps)`` (environment actions, then
  ε-actions); for a ``Box`` environment action a ``Dict`` of ``env`` (float
  ``(num_envs, d)``) and ``epsilon`` (int: 0 moves the environment, ``k`` takes ε-action
  ``k - 1``).
* ``info`` (arrays over the rows): ``action_mask`` (``U(x)``, bool
  ``(num_envs, A + n_eps)``), ``discount`` (Eq. 12, the per-step discount),
  ``eldgba_state``, ``automaton_state``, ``frontier`` (bit mask), ``accepting``,
  ``round_completed``, ``violated``, ``rejected``, ``unsafe``, ``epsilon``,
  ``action_valid``, and ``state`` (the model state) for environments with an exact model.
* Episodes end by ``terminated`` (the task's terminal states: ``on_violation`` /
  ``on_accept`` terminate, or the environment's own termination) or ``truncated`` (the environment's time limit, or
  ``max_episode_steps`` product steps). Rows are reset in the same step
  (``AutoresetMode.SAME_STEP``): the returned observation is the new episode's, and
  ``info["final_obs"]``, ``info["final_info"]`` (masked by ``info["_final_obs"]``) hold
  the last ones.
* ``reset(seed=s)`` seeds one generator for all rows (as the deep learners do);
  ``reset(seed=[s_0, ..., s_n-1])`` on an environment with an exact model gives every row
  its own stream, so that row ``i`` follows ``ProductEnv(env, task).reset(seed=s_i)``
  exactly under the same actions.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deepqsq.errors import EnvError
from deepqsq.product.batch_env import make_batch_env
from deepqsq.product.task import Task
from deepqsq.product.vector import VectorProduct
from deepqsq.rng import UniformStreams, make_generator


class ProductVectorEnv(VectorEnv):
    """``num_envs`` runs of ``env x task`` (module docstring).

    Args:
        env: A gymnasium environment (copied: its ``batched`` array form where it has
            one, else ``num_envs`` copies) or a :class:`~deepqsq.product.batch_env.BatchEnv`.
        task: A :class:`Task` or an LTL formula.
        num_envs: The rows (ignored for a BatchEnv, which has its own).
        max_episode_steps: Truncate an episode after this many product steps (None: no limit).

    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, env: Any, task: Task | str, num_envs: int = 1, *, max_episode_steps: int | None = None) -> None:
        self.task = Task.make(task)
        batch = env if hasattr(env, "letters") and hasattr(env, "n") else make_batch_env(env, self.task, num_envs)
        self.product = VectorProduct(batch, self.task)
        self.batch = batch
        self.num_envs = batch.n
        p = self.product
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(p.obs_dim,), dtype=np.float32)
        n_eps = self.task.automaton.n_eps
        if p.action_dim:
            low, high = batch.action_low.astype(np.float32), batch.action_high.astype(np.float32)
            box = gym.spaces.Box(low, high, dtype=np.float32)  # the environment's own Box
            self.single_action_space = gym.spaces.Dict({"env": box, "epsilon": gym.spaces.Discrete(1 + n_eps)})
        else:
            self.single_action_space = gym.spaces.Discrete(p.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.max_episode_steps = max_episode_steps
        self._rng: np.random.Generator | UniformStreams = make_generator(None)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._rows = np.arange(self.num_envs)
        self._started = False

    # ------------------------------------------------------------ helpers
    def _info(self, out=None) -> dict[str, Any]:
        p, auto = self.product, self.task.automaton
        e = p.e
        n = self.num_envs
        info: dict[str, Any] = {
            "action_mask": p.action_mask(),
            "discount": np.full(n, self.task.gamma_F) if out is None else out.discount.copy(),
            "eldgba_state": e.copy(),
            "automaton_state": auto.q[e].copy(),
            "frontier": auto.frontier[e].copy(),
            "violated": auto.violation[e].copy(),
            "rejected": auto.sink[e].copy(),
            "unsafe": self.batch.unsafe().copy(),  # the current state's labels, as ProductEnv reports them
        }
        zeros = np.zeros(n, dtype=bool)
        for key, attr in (("accepting", "accepting"), ("round_completed", "round_completed"), ("epsilon", "epsilon")):
            info[key] = zeros.copy() if out is None else getattr(out, attr).copy()
        info["action_valid"] = np.ones(n, dtype=bool) if out is None else out.valid.copy()
        state = getattr(self.batch, "state", None)
        if getattr(self.batch, "model", None) is not None and isinstance(state, np.ndarray):
            info["state"] = state.copy()
        return info

    def _seed(self, seed: int | Sequence[int] | None) -> None:
        if seed is None:
            if not self._started:
                self._rng = make_generator(None)
            return
        if isinstance(seed, int | np.integer):
            self._rng = make_generator(int(seed))
            return
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise EnvError(f"reset(seed=...) got {len(seeds)} seeds for {self.num_envs} rows")
        if getattr(self.batch, "model", None) is None:
            raise EnvError("a seed per row needs an environment with an exact model; pass one int seed")
        self._rng = UniformStreams(seeds)

    def _split(self, actions) -> tuple[np.ndarray, np.ndarray | None]:
        p = self.product
        if p.action_dim:
            if not isinstance(actions, dict) or set(actions) != {"env", "epsilon"}:
                raise EnvError("a Box environment's product takes actions {'env': (n, d) floats, 'epsilon': (n,) ints}")
            eps = np.asarray(actions["epsilon"], dtype=np.int64).reshape(self.num_envs)
            n_eps = self.task.automaton.n_eps
            if ((eps < 0) | (eps > n_eps)).any():
                raise EnvError(f"actions['epsilon'] must lie in [0, {n_eps}], got {eps.tolist()}")
            env_actions = np.asarray(actions["env"], dtype=np.float64).reshape(self.num_envs, p.action_dim)
            return np.where(eps == 0, 0, p.n_env_actions + eps - 1), env_actions
        raw = np.asarray(actions)
        if not np.issubdtype(raw.dtype, np.integer):
            raise EnvError(f"actions must be integers, got dtype {raw.dtype}")
        a = raw.astype(np.int64).reshape(-1)
        if a.shape != (self.num_envs,):
            raise EnvError(f"step takes one action per row: shape ({self.num_envs},), got {np.shape(actions)}")
        if ((a < 0) | (a >= p.n_actions)).any():
            raise EnvError(f"actions must lie in [0, {p.n_actions - 1}], got {a.tolist()}")
        return a, None

    # ---------------------------------------------------------------- API
    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        """Start every row anew (module docstring for ``seed``)."""
        self._seed(seed)
        self._started = True
        self.product.reset(self._rows, self._rng)
        self._elapsed[:] = 0
        return self.product.observe(), self._info()

    def step(self, actions):
        """One product action per row; rows whose episode ends are reset at once."""
        if not self._started:
            raise EnvError("call reset() before step()")
        a, env_actions = self._split(actions)
        absorbed = getattr(self.batch, "absorbed", None)  # copies of a gymnasium env that terminated
        before = None if absorbed is None else absorbed.copy()
        out = self.product.step(a, np.ones(self.num_envs, dtype=bool), self._rng, env_actions)
        self._elapsed += 1
        terminated = out.terminated.copy()
        if before is not None:
            terminated |= self.batch.absorbed & ~before  # the environment ended it, as ProductEnv reports
        truncated = out.truncated.copy()
        if self.max_episode_steps:
            truncated |= (self._elapsed >= self.max_episode_steps) & ~terminated
        obs = self.product.observe()
        info = self._info(out)
        done = terminated | truncated
        if done.any():
            rows = np.flatnonzero(done)
            info["final_obs"] = obs.copy()
            info["final_info"] = {k: v.copy() for k, v in info.items()}
            info["_final_obs"] = done.copy()
            info["_final_info"] = done.copy()
            self.product.reset(rows, self._rng)
            self._elapsed[rows] = 0
            obs = self.product.observe()
            fresh = self._info()
            for key in fresh:
                info[key][rows] = fresh[key][rows]
        return obs, out.reward.copy(), terminated, truncated, info
