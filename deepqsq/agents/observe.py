"""Reading the product's observation and info back into what a learner scores.

:meth:`deepqsq.agents.base.Model.predict` takes what :class:`deepqsq.ProductEnv`
returns, one step or a batch of them:

* the observation: the ``Dict`` (``env``, ``automaton``, ``frontier``) or the flat
  vector of ``ProductEnv(..., flatten=True)`` (``[flatten(env obs), one_hot(q), T]``);
  batched, every entry gains a leading axis ``(n, ...)`` (as a gymnasium ``VectorEnv``
  of product copies returns them);
* ``info`` (optional): ``action_mask`` ``(U,)`` or ``(n, U)`` restricts the choice to
  the available actions; for environments with an exact model, ``state`` (the model
  state, put in ``info`` by the model environments) is how the state is found when the
  observation is not the state index itself.

The E-LDGBA state is read from the observation (the pair automaton state, frontier is
one E-LDGBA state), so prediction needs no memory: it is stateless.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from deepqsq.errors import EnvError


@dataclass(frozen=True)
class Decoded:
    """A batch of product states, as a learner scores them.

    Attributes:
        features: float32 ``(n, d)``: the flattened environment observations.
        e: int64 ``(n,)``: the E-LDGBA states.
        mask: bool ``(n, U)``: the actions that may be chosen.
        state: int64 ``(n,)``: the model states (environments with an exact model), else None.
        single: The input was one observation (the answer is then one action).

    """

    features: np.ndarray
    e: np.ndarray
    mask: np.ndarray
    state: np.ndarray | None
    single: bool


class ObservationReader:
    """Decodes the observations of ``ProductEnv(env, task)`` for one env and task.

    Args:
        env_space: The environment's observation space.
        task: The compiled task.
        n_env_actions: The environment's actions.
        model: The environment's exact model, or None.

    """

    def __init__(
        self, env_space: gym.Space, task, n_env_actions: int, model=None, batch_dim: int | None = None
    ) -> None:
        self.space = env_space
        self.task = task
        auto = task.automaton
        self.n_q = task.ldgba.n_states
        self.n_sets = task.ldgba.n_sets
        self.env_dim = gym.spaces.flatdim(env_space)
        self.n_env_actions = n_env_actions
        self.model = model
        self.batch_dim = batch_dim
        """The feature width of the environment's batched form (a ProductVectorEnv row
        holds those features; for a model they may differ from the flattened
        observation, and the model state in ``info`` is read instead)."""
        self._e_of = {
            (int(q), bits.tobytes()): e
            for e, (q, bits) in enumerate(zip(auto.q, auto.frontier_bits.astype(np.uint8), strict=True))
        }

    @property
    def flat_dim(self) -> int:
        """The length of the flat product observation."""
        return self.env_dim + self.n_q + self.n_sets

    def read(self, obs: Any, info: dict[str, Any] | None = None) -> Decoded:
        """Decode one observation or a batch (see the module docstring).

        Raises:
            EnvError: For an observation of the wrong shape or an automaton part that is
                no state of this task's E-LDGBA (one line naming it).

        """
        if isinstance(info, list | tuple):  # one info per row (gymnasium's DictInfoToList, SB3's VecEnv)
            info = {k: np.stack([np.asarray(i[k]) for i in info]) for k in ("action_mask", "state") if k in info[0]}
        if info is not None and not isinstance(info, dict):
            raise EnvError(f"info must be the dict ProductEnv returned (or a list of them), got {type(info).__name__}")
        if isinstance(obs, dict):
            env_obs, q, frontier, single = self._from_dict(obs)
            flat = None
        else:
            flat, q, frontier, single = self._from_flat(obs)
            env_obs = None
        n = len(q)
        frontier = (np.asarray(frontier).reshape(n, self.n_sets) > 0.5).astype(np.uint8)
        try:
            e = np.array(
                [self._e_of[(int(qi), fi.tobytes())] for qi, fi in zip(q, frontier, strict=True)], dtype=np.int64
            )
        except KeyError:
            raise EnvError(
                "the observation's automaton state and frontier are no state of this task's automaton "
                "(an observation of another task?)"
            ) from None
        features, state = self._env_part(flat, env_obs, n, single, info)
        mask = self._mask(info, e, state, n, single)
        return Decoded(features=features, e=e, mask=mask, state=state, single=single)

    # ------------------------------------------------------------ parts
    def _from_flat(self, obs):
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x = x[None] if single else x
        tail = self.n_q + self.n_sets
        if (
            x.ndim == 2
            and self.model is not None
            and self.batch_dim is not None
            and x.shape[1] == self.batch_dim + tail
        ):
            head = self.batch_dim  # a ProductVectorEnv row: batched features, the state comes from info
            q_part = x[:, head : head + self.n_q]
            return x[:, :head], q_part.argmax(axis=1), x[:, head + self.n_q :], single
        if x.ndim != 2 or x.shape[1] != self.flat_dim:
            raise EnvError(
                f"observation of shape {np.shape(obs)}: this model expects the product observation, a Dict "
                f"or a flat vector of length {self.flat_dim} ({self.env_dim} env + {self.n_q} automaton + "
                f"{self.n_sets} frontier), or a batch (n, {self.flat_dim})"
            )
        q_part = x[:, self.env_dim : self.env_dim + self.n_q]
        return x[:, : self.env_dim], q_part.argmax(axis=1), x[:, self.env_dim + self.n_q :], single

    def _from_dict(self, obs):
        missing = {"env", "automaton", "frontier"} - set(obs)
        if missing:
            raise EnvError(f"the observation Dict lacks {', '.join(sorted(missing))} (pass ProductEnv's observation)")
        q = np.asarray(obs["automaton"], dtype=np.int64)
        single = q.ndim == 0
        q = q.reshape(-1)
        if (q < 0).any() or (q >= self.n_q).any():
            raise EnvError(f"observation['automaton'] = {q.tolist()} is outside Discrete({self.n_q})")
        return obs["env"], q, obs["frontier"], single

    def _flatten_env(self, env_obs, n: int, single: bool) -> np.ndarray:
        if single:
            items = [env_obs]
        elif isinstance(self.space, gym.spaces.Discrete | gym.spaces.Box | gym.spaces.MultiBinary):
            items = list(np.asarray(env_obs))
        else:
            items = list(env_obs)
        if len(items) != n:
            raise EnvError(f"the observation holds {len(items)} env observations for {n} automaton states")
        out = np.empty((n, self.env_dim), dtype=np.float32)
        for i, item in enumerate(items):
            if isinstance(self.space, gym.spaces.Box) and np.shape(item) != self.space.shape:
                raise EnvError(
                    f"observation['env'] of shape {np.shape(item)}: the environment's observations have shape "
                    f"{self.space.shape}"
                )
            try:
                out[i] = gym.spaces.flatten(self.space, item)
            except (ValueError, TypeError, IndexError) as exc:
                raise EnvError(f"observation['env'] does not fit {self.space}: {exc}") from None
        return out

    def _env_part(self, flat, raw, n: int, single: bool, info):
        features = flat if flat is not None else self._flatten_env(raw, n, single)
        from_batch = flat is not None and flat.shape[1] != self.env_dim
        if self.model is None:
            return features, None
        state = None
        if info is not None and "state" in info:
            state = np.asarray(info["state"], dtype=np.int64).reshape(-1)
        elif isinstance(self.space, gym.spaces.Discrete) and not from_batch:
            state = (
                features.argmax(axis=1)
                if raw is None
                else np.asarray(raw, dtype=np.int64).reshape(-1) - self.space.start
            )
        if state is None or len(state) != n:
            raise EnvError(
                "this environment has an exact model: pass the info that ProductEnv returned with the "
                "observation (its 'state' entry names the model state)"
            )
        if (state < 0).any() or (state >= self.model.n_states).any():
            raise EnvError(
                f"info['state'] = {state.tolist()} is not a state of the model ({self.model.n_states} states)"
            )
        return features, state

    def _mask(self, info, e: np.ndarray, state, n: int, single: bool) -> np.ndarray:
        u = self.n_env_actions + self.task.automaton.n_eps
        given = None if info is None else info.get("action_mask")
        if given is not None:
            mask = np.asarray(given, dtype=bool).reshape(n, -1)
            if mask.shape[1] != u:
                raise EnvError(f"info['action_mask'] has {mask.shape[1]} actions; this product has {u}")
            return mask
        if state is not None:
            env_mask = self.model.available[state]
        else:
            env_mask = np.ones((n, self.n_env_actions), dtype=bool)
        return self.task.action_mask(env_mask, e)
