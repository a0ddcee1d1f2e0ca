"""Gymnasium environments that simulate an exact model (:class:`ExplicitMDP`).

:class:`ModelEnv` is the single-run environment, :class:`ModelVectorEnv` its native
vectorized twin (gymnasium's ``vector_entry_point``): both sample with
:meth:`ExplicitMDP.sample_next` and draw exactly one uniform per ``reset`` and one per
``step``, so sub-environment ``i`` of a vector env reset with ``seed`` follows the
same trajectory as a single env reset with ``seed + i`` under the same actions.

Contracts:

* observations are the state index (``Discrete(n_states)``) unless a subclass maps
  states to other features;
* the env's own reward is 0 (rewards come from the automaton product);
* episodes never terminate by themselves; truncation comes from ``TimeLimit`` (single)
  or ``max_episode_steps`` (vector);
* ``info`` holds ``labels`` (tuple of propositions of the state, sorted),
  ``label_mask`` (int, bit ``i`` = ``label_names[i]``), ``action_mask`` (bool per
  action) and ``action_valid`` after a step. An action the model does not offer in
  the current state is a no-op (the state stays; ``action_valid`` is False), so every
  action of ``action_space`` is accepted, as gymnasium requires.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deepqsq.models.mdp import ExplicitMDP
from deepqsq.rng import UniformStreams


class _ModelMixin:
    """Observation table and info shared by the single and the vector env, and the
    deepqsq environment contract (:mod:`deepqsq.contract`).
    """

    model: ExplicitMDP
    default_formula: str | None = None
    """The task to train when a config gives none (set by the factories of the paper's grids)."""
    label_noise: float = 0.0
    """Probability that the agent's safety sensor reports the wrong safety status."""

    def _setup_model(self, model: ExplicitMDP) -> None:
        self.model = model
        self.label_names: tuple[str, ...] = tuple(sorted(model.propositions))
        self._label_mask = model.letters(self.label_names)
        self._label_tuples = tuple(tuple(sorted(lab)) for lab in model.labels)
        self._obs_space, self._obs_table = self._observation_table()

    def _observation_table(self) -> tuple[gym.Space, np.ndarray]:
        """``(space, table)``: the observation of state ``s`` is ``table[s]``."""
        n = self.model.n_states
        return gym.spaces.Discrete(n), np.arange(n, dtype=np.int64)

    def observe(self, state: int) -> Any:
        """The observation of one state (a fresh array for vector observations)."""
        obs = self._obs_table[state]
        return obs.copy() if isinstance(obs, np.ndarray) else obs

    # ------------------------------------------------ deepqsq contract
    def exact_model(self) -> ExplicitMDP:
        """The model this environment simulates."""
        return self.model

    def grid_geometry(self):
        """None: an explicit model has no grid (grid worlds override this)."""
        return None

    def batched(self, aps, unsafe, n: int):
        """``n`` array copies for deep mode (features: one-hot states)."""
        from deepqsq.product.batch_env import ModelBatchEnv

        return ModelBatchEnv(self.model, aps, unsafe, n, np.eye(self.model.n_states, dtype=np.float32))

    def state_info(self, state: int) -> dict[str, Any]:
        """The info of a single state: its labels, their bit mask, the available
        actions and ``state``, the model state (what :meth:`deepqsq.agents.Model.predict`
        scores when the observation is not the state index).
        """
        return {
            "labels": self._label_tuples[state],
            "label_mask": int(self._label_mask[state]),
            "state": int(state),
            "action_mask": self.model.available[state].copy(),
        }


class ModelEnv(_ModelMixin, gym.Env):
    """A single run on an exact model.

    Args:
        model: The model to simulate.
        render_mode: ``"ansi"`` for a text rendering, or None.

    Reset options:
        ``{"state": s}`` starts in state ``s`` instead of sampling the initial
        distribution (a uniform is still drawn, to keep streams aligned).

    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, model: ExplicitMDP, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; use one of {self.metadata['render_modes']}"
            )
        self._setup_model(model)
        self.observation_space = self._obs_space
        self.action_space = gym.spaces.Discrete(model.n_actions)
        self.render_mode = render_mode
        self.state: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        u = self.np_random.random()
        start = (options or {}).get("state")
        if start is None:
            self.state = int(self.model.sample_start(u))
        else:
            start = int(start)
            if not 0 <= start < self.model.n_states:
                raise ValueError(f"options['state'] = {start} is out of range [0, {self.model.n_states - 1}]")
            self.state = start
        return self.observe(self.state), self.state_info(self.state)

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a < self.model.n_actions:
            raise ValueError(f"action {action!r} is outside Discrete({self.model.n_actions})")
        u = self.np_random.random()
        valid = bool(self.model.available[self.state, a])
        if valid:
            self.state = self.model.sample_next_one(self.state, a, u)
        info = self.state_info(self.state)
        info["action_valid"] = valid
        return self.observe(self.state), 0.0, False, False, info

    def render(self) -> str | None:
        if self.render_mode == "ansi":
            return f"state {self.model.name(self.state)} labels {set(self._label_tuples[self.state]) or '{}'}\n"
        return None


class ModelVectorEnv(_ModelMixin, VectorEnv):
    """Many independent runs on one exact model, stepped with numpy.

    Args:
        model: The model to simulate.
        num_envs: Number of sub-environments.
        max_episode_steps: Truncate episodes after this many steps (None: never).
        render_mode: Not supported (None).

    Autoreset follows gymnasium's next-step mode: after a sub-environment is
    truncated, the next ``step`` resets it (its action is ignored) and returns the
    first observation with reward 0 and both flags False.

    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self, model: ExplicitMDP, num_envs: int = 1, max_episode_steps: int | None = None, render_mode=None
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        self._setup_model(model)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = self._obs_space
        self.single_action_space = gym.spaces.Discrete(model.n_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._streams = UniformStreams([None] * self.num_envs)
        self.states = np.zeros(self.num_envs, dtype=np.int64)
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._rows = np.arange(self.num_envs)

    def _infos(self) -> dict[str, np.ndarray]:
        return {
            "label_mask": self._label_mask[self.states],
            "action_mask": self.model.available[self.states],
            "state": self.states.copy(),
        }

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} environments")
            for i, s in enumerate(seeds):
                self._streams.reseed(i, s)
        u = self._streams.draw()
        starts = (options or {}).get("state")
        self.states = (
            self.model.sample_start(u)
            if starts is None
            else np.broadcast_to(np.asarray(starts), (self.num_envs,)).astype(np.int64).copy()
        )
        self._elapsed[:] = 0
        self._needs_reset[:] = False
        return self._obs_table[self.states], self._infos()

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        if ((actions < 0) | (actions >= self.model.n_actions)).any():
            raise ValueError(f"actions must lie in [0, {self.model.n_actions - 1}]")
        u = self._streams.draw()
        resetting = self._needs_reset
        stepping = ~resetting
        valid = self.model.available[self.states, actions] & stepping
        nxt = self.model.sample_next(self.states, actions, u)
        new_states = np.where(valid, nxt, self.states)
        if resetting.any():
            new_states = np.where(resetting, self.model.sample_start(u), new_states)
        self.states = new_states
        self._elapsed = np.where(resetting, 0, self._elapsed + 1)
        truncated = np.zeros(self.num_envs, dtype=bool)
        if self.max_episode_steps is not None:
            truncated = stepping & (self._elapsed >= self.max_episode_steps)
        self._needs_reset = truncated.copy()
        terminated = np.zeros(self.num_envs, dtype=bool)
        infos = self._infos()
        infos["action_valid"] = valid | resetting
        return self._obs_table[self.states], np.zeros(self.num_envs), terminated, truncated, infos
