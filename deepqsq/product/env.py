"""The embedded product MDP (Definition 4) as a gymnasium wrapper, built on the fly.

``ProductEnv(env, task)`` runs any gymnasium environment with discrete actions in
lockstep with the task's E-LDGBA.

Label timing: the automaton reads the label of the state *entered*. After ``reset``
it has read ``L(s_0)`` (it starts in ``delta((q0, F), L(s_0))``); after each env step
it reads ``L(s')``. So the automaton state always accounts for the whole trace so
far, and a violation is seen on the step that causes it.

Observation (``Dict``, or one float32 vector with ``flatten=True``):

* ``"env"``: the environment's observation;
* ``"automaton"``: the LDGBA state ``q`` (``Discrete(|Q|)``);
* ``"frontier"``: the frontier ``T`` (``MultiBinary(f)``, 1 = not yet visited).

The flat vector is ``[flatten(env obs), one_hot(q), T]`` (gymnasium's ``flatten`` of
the env space: one-hot for ``Discrete``).

Actions: ``0..A-1`` are the environment's (``start + a`` for a ``Discrete(A, start)``),
``A..A+n_eps-1`` the ε-actions (one per limit-deterministic component). An ε-action moves only the automaton (the env is
not stepped, nothing is earned). ``info["action_mask"]`` says which actions are
available; an unavailable one is a no-op (``info["action_valid"]`` is False).

An environment with a ``Box`` action space (continuous actions) gets the action space
``Dict(env=Box, epsilon=Discrete(1 + n_eps))``: ``epsilon = 0`` moves the environment
with the value under ``"env"``, ``epsilon = k >= 1`` takes ε-action ``k`` (the value
under ``"env"`` is then ignored). The product's discrete actions are then ``0`` (move)
and ``1..n_eps``, and ``info["action_mask"]`` has ``1 + n_eps`` entries in that order.

``info`` after every step (and reset): ``labels``, ``automaton_state``,
``eldgba_state``, ``frontier`` (bit mask), ``accepting`` (this step removed an
accepting set: reward ``1 - r_F``), ``round_completed`` (``B``), ``violated`` (the
automaton is in the violation sink of the safety part), ``rejected`` (in any
rejecting sink), ``unsafe`` (``L(s') ∩ L_us ≠ ∅``), ``discount`` (Eq. 12),
``epsilon`` (the step was an ε-move), ``action_mask``, ``action_valid``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable
from typing import Any

import gymnasium as gym
import numpy as np

import deepqsq.product.law as law
from deepqsq.errors import EnvError
from deepqsq.product.task import Task

Labeler = Callable[[Any, dict[str, Any]], Iterable[str]]
"""``labeler(observation, info) -> labels`` for envs that do not put ``labels`` in info."""


def env_propositions(env: gym.Env) -> frozenset[str] | None:
    """The propositions an environment declares it can produce (:mod:`deepqsq.contract`)."""
    from deepqsq.contract import describe

    view = describe(env)
    if view.model is not None:
        return view.model.propositions
    return None if view.label_names is None else frozenset(view.label_names)


class ProductEnv(gym.Wrapper):
    """``M x A_phi`` as a gymnasium environment.

    Args:
        env: A gymnasium env with a ``Discrete`` or ``Box`` action space.
        task: A :class:`Task` or an LTL formula (then ``task_kwargs`` build the task:
            ``r_F``, ``gamma_F``, ``shaping``, ``on_violation``, ``unsafe``).
        labeler: Computes the labels of a state from ``(obs, info)``; default: read
            ``info["labels"]``.
        flatten: Return one float32 vector instead of a Dict.

    Raises:
        EnvError: If the action space is neither ``Discrete`` nor ``Box``.

    """

    def __init__(
        self,
        env: gym.Env,
        task: Task | str,
        *,
        labeler: Labeler | None = None,
        flatten: bool = False,
        **task_kwargs: Any,
    ) -> None:
        super().__init__(env)
        self.box = isinstance(env.action_space, gym.spaces.Box)
        if not (isinstance(env.action_space, gym.spaces.Discrete) or self.box):
            raise EnvError(f"the product needs a Discrete or Box action space, got {env.action_space}")
        self.task = Task.make(task, **task_kwargs)
        self.labeler = labeler
        self._act_start = int(getattr(env.action_space, "start", 0))  # Discrete(n, start): env action a is start + a
        self.flatten = flatten
        auto = self.task.automaton
        self.automaton = auto
        self.n_env_actions = 1 if self.box else int(env.action_space.n)
        self.n_eps = auto.n_eps
        produced = env_propositions(env)
        if produced is not None:
            missing = self.task.check_propositions(produced)
            if missing:
                warnings.warn(f"the environment never produces {', '.join(missing)} (used by the task)", stacklevel=2)
        ldgba = self.task.ldgba
        self._dict_space = gym.spaces.Dict(
            {
                "env": env.observation_space,
                "automaton": gym.spaces.Discrete(ldgba.n_states),
                "frontier": gym.spaces.MultiBinary(ldgba.n_sets),
            }
        )
        self._env_flat_dim = gym.spaces.flatdim(env.observation_space)
        if flatten:
            dim = self._env_flat_dim + ldgba.n_states + ldgba.n_sets
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
            if isinstance(env.observation_space, gym.spaces.Box):
                low = np.concatenate([env.observation_space.low.ravel(), np.zeros(dim - self._env_flat_dim)])
                high = np.concatenate([env.observation_space.high.ravel(), np.ones(dim - self._env_flat_dim)])
                self.observation_space = gym.spaces.Box(
                    low.astype(np.float32), high.astype(np.float32), dtype=np.float32
                )
            elif isinstance(env.observation_space, gym.spaces.Discrete):
                self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(dim,), dtype=np.float32)
        else:
            self.observation_space = self._dict_space
        if self.box:
            self.action_space = gym.spaces.Dict(
                {"env": env.action_space, "epsilon": gym.spaces.Discrete(1 + self.n_eps)}
            )
        else:
            self.action_space = gym.spaces.Discrete(self.n_env_actions + self.n_eps)
        self._letters: dict[Any, int] = {}
        self._unsafe = frozenset(self.task.unsafe)
        self._e = 0
        self._env_obs: Any = None
        self._env_info: dict[str, Any] = {}
        self._tphi: np.ndarray | None = None

    # ------------------------------------------------------------ helpers
    def _labels(self, obs: Any, info: dict[str, Any]) -> tuple[str, ...]:
        if self.labeler is not None:
            return tuple(self.labeler(obs, info))
        labels = info.get("labels")
        if labels is None:
            raise EnvError("the environment puts no 'labels' in info; pass labeler=...")
        return labels if isinstance(labels, tuple) else tuple(labels)

    def _letter(self, labels: tuple[str, ...]) -> int:
        letter = self._letters.get(labels)
        if letter is None:
            letter = self._letters[labels] = self.task.ldgba.letter(labels)
        return letter

    def _observation(self) -> Any:
        auto = self.automaton
        q = int(auto.q[self._e])
        frontier = auto.frontier_bits[self._e]
        if not self.flatten:
            return {"env": self._env_obs, "automaton": q, "frontier": frontier.copy()}
        ldgba = self.task.ldgba
        out = np.zeros(self.observation_space.shape[0], dtype=np.float32)
        out[: self._env_flat_dim] = gym.spaces.flatten(self.env.observation_space, self._env_obs)
        out[self._env_flat_dim + q] = 1.0
        out[self._env_flat_dim + ldgba.n_states :] = frontier
        return out

    def action_mask(self) -> np.ndarray:
        """bool ``(A + n_eps,)``: the actions available in the current product state."""
        env_mask = self._env_info.get("action_mask")
        if env_mask is None:
            env_mask = np.ones(self.n_env_actions, dtype=bool)
        return self.task.action_mask(env_mask, self._e)

    def _info(self, labels, accepting: bool, completed: bool, discount: float, eps: bool, valid: bool) -> dict:
        auto = self.automaton
        e = self._e
        info = dict(self._env_info)
        info.update(
            labels=labels,
            automaton_state=int(auto.q[e]),
            eldgba_state=e,
            frontier=int(auto.frontier[e]),
            accepting=accepting,
            round_completed=completed,
            violated=bool(auto.violation[e]),
            rejected=bool(auto.sink[e]),
            unsafe=bool(self._unsafe.intersection(labels)),
            discount=discount,
            epsilon=eps,
            action_valid=valid,
        )
        info["action_mask"] = self.action_mask()
        return info

    # ---------------------------------------------------------------- API
    @property
    def eldgba_state(self) -> int:
        """The current E-LDGBA state index."""
        return self._e

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        labels = self._labels(obs, info)
        self._env_obs, self._env_info = obs, info
        if self.task.shaping:
            self._tphi = np.zeros((1, self.automaton.n_states), dtype=bool)
        self._e = int(law.start(self.task, np.array([self._letter(labels)]), self._tphi)[0])
        self._last_labels = labels
        return self._observation(), self._info(labels, False, False, self.task.gamma_F, False, True)

    def step(self, action):
        """One product step: the law of :func:`deepqsq.product.law.automaton_step` for one run."""
        env_action = None
        if self.box:
            if not isinstance(action, dict) or "epsilon" not in action or "env" not in action:
                raise ValueError(f"action {action!r} is not a mapping with keys 'env' and 'epsilon'")
            a, env_action = int(action["epsilon"]), action["env"]
        else:
            a = int(action)
        n_actions = self.n_env_actions + self.n_eps
        if not 0 <= a < n_actions:
            raise ValueError(f"action {action!r} is outside Discrete({n_actions})")
        eps = a >= self.n_env_actions
        moved = not eps and bool(self.action_mask()[a])  # an unavailable env action is a no-op
        labels, env_term, env_trunc, valid_env = self._last_labels, False, False, True
        if moved:
            obs, _, env_term, env_trunc, env_info = self.env.step(env_action if self.box else a + self._act_start)
            valid_env = bool(env_info.get("action_valid", True))
            labels = self._labels(obs, env_info)
            self._env_obs, self._env_info = obs, env_info
            self._last_labels = labels
        out = law.automaton_step(
            self.task,
            np.array([self._e]),
            np.array([self._letter(labels) if moved else 0]),
            np.array([moved]),
            np.array([a - self.n_env_actions if eps else -1]),
            self._tphi,
        )
        self._e = int(out.eldgba[0])
        valid = bool(out.valid[0]) and valid_env
        info = self._info(
            labels, bool(out.accepting[0]), bool(out.round_completed[0]), float(out.discount[0]), eps, valid
        )
        terminated = bool(env_term) or bool(out.terminated[0])
        return self._observation(), float(out.reward[0]), terminated, bool(env_trunc), info
