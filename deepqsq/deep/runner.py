"""The deep learner: Double DQN over the product, as a :class:`~deepqsq.learners.base.Learner`.

Each run owns ``dqn.n_envs`` copies of the environment inside a
:class:`~deepqsq.product.vector.VectorProduct`, a :class:`~deepqsq.deep.dqn.DQN`, a
replay buffer, optional :class:`~deepqsq.deep.safety.LearnedSafety` and its own
random generator (:class:`~deepqsq.deep.run_state.DeepRun`). The trainer drives all
runs through episodes of ``steps_per_episode`` vector steps, like the tabular
learner: all copies reset together at an episode start, a copy that terminates
waits for the next episode. With ``train.autoreset`` a copy whose episode ends (a
terminal step, a time limit of the environment, or ``train.max_episode_steps``
product steps) starts a new one at once, the finished one goes to the episode log
(``episodes.csv``: :meth:`DQNRunner.episode_log`), and the copies go on across
training episodes, which then only mark where the sums, schedules and evaluations
fall (the benchmark's step budget: ``episodes x steps_per_episode x dqn.n_envs``
env steps per run).

The pieces, one file each (as Stable-Baselines3 splits DQN):

* collection, one vector step: :func:`deepqsq.deep.collect.collect_step`;
* replay and relabelling: :class:`~deepqsq.deep.replay.ReplayBuffer`,
  :func:`deepqsq.deep.relabel.store_counterfactual`, n-step segments
  (:class:`~deepqsq.deep.nstep.NStepQueue`);
* the update schedule: :func:`deepqsq.deep.update.maybe_update`;
* evaluation: the learner contract's three members here, everything else in
  :mod:`deepqsq.learners.evaluation`;
* checkpoints: :meth:`DeepRun.state_dict`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from deepqsq.deep.collect import collect_step
from deepqsq.deep.run_state import DeepRun, episode_stats
from deepqsq.deep.update import maybe_update
from deepqsq.explore.selectors import Selector, select_batch
from deepqsq.learners.algorithm1 import OUTCOMES
from deepqsq.learners.scoring import eq25_scores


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
        self.beta = float(config.safety.beta) if config.safety.enabled else 0.0
        self.state = [DeepRun(env, task, config, config.train.seed + r, self.device) for r in range(self.runs)]
        self.n_actions = self.state[0].product.n_actions
        self._param = selector.parameter(1)
        self._table = selector.table(self._param, self.n_actions)
        self.live_e = task.live
        self.autoreset = DeepAutoReset(bool(config.train.autoreset), int(config.train.max_episode_steps))
        self._log: list[tuple[int, int, int, float, str]] = []

    # ------------------------------------------------------------ training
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
        eq25_scores(np.zeros((1, self.n_actions)), np.zeros((1, self.n_actions)), np.zeros(1), 0.0)

    def begin_episode(self, episode: int) -> None:
        self._param = self.selector.parameter(episode)
        self._table = self.selector.table(self._param, self.n_actions)
        for run in self.state:
            if run.plan is not None and run.safety.trained:
                run.plan.replan(run.safety.transition_probs())
            run.reset(keep_going=self.autoreset.on and run.started)

    def advance(self, steps: int) -> None:
        for _ in range(steps):
            for index, run in enumerate(self.state):
                self._step(run, index)

    def _step(self, run: DeepRun, index: int = 0) -> None:
        """One vector step of run number ``index``, the updates due, and
        (``train.autoreset``) the restart of the copies whose episode ended.
        """
        cfg = self.config.dqn
        out, rows = collect_step(
            run, self.selector, self._param, self._table, self.beta, self.live_e, self.config.agent.counterfactual
        )
        maybe_update(run, cfg, self.device)
        if self.autoreset.on:
            self._restart_ended(index, run, out, rows)
        if run.nstep is not None:
            run.nstep.commit(run.buffer, run.product)

    def _restart_ended(self, index: int, run: DeepRun, out, rows: np.ndarray) -> None:
        """Log and restart the copies of ``run`` whose episode ended with this step."""
        stop = run.nstep.mark_stop if run.nstep is not None else None
        restart_ended(self.autoreset, self.task, self._log, index, run, out, rows, stop)

    def episode_log(self) -> list[tuple[int, int, int, float, str]]:
        """The episodes finished since the last call (``train.autoreset``), in the order
        each run finished them: ``(run, product steps, env steps, reward, outcome)``,
        the outcome one of ``cut`` (``train.max_episode_steps`` or the environment's time
        limit), ``done`` (the task done) or ``failed`` (another terminal step).
        """
        taken, self._log = self._log, []
        return taken

    def end_episode(self) -> dict[str, np.ndarray]:
        return episode_stats(self.state, self._param)

    def state_dict(self) -> dict:
        return {"param": self._param, "runs": [r.state_dict() for r in self.state], "log": list(self._log)}

    def load_state_dict(self, d: dict) -> None:
        self._param = d["param"]
        self._log = list(d.get("log", []))
        self._table = self.selector.table(self._param, self.n_actions)
        for r, s in zip(self.state, d["runs"], strict=True):
            r.load_state_dict(s)

    # ---------------------------------------------------------- evaluation
    def q_values(self, run: int, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``Q`` of the network the run acts by (``dqn.act_with``) at model states ``s`` and
        E-LDGBA states ``e`` (with a plan, the planned values on the cells entered).
        """
        r = self.state[run]
        return r.scores(r.product.observe(e, r.env.table[s]), s, e)

    def safety_model(self, run: int):
        """The run's learned safety values where they have a table form (grids), else None."""
        safety = self.state[run].safety
        return safety if safety is not None and safety.kind == "grid" else None

    def rollout_env(self, run: int, n: int):
        return self.state[run].env.resized(n)

    def rollout_scores(self, run: int, product, safe: bool, generator) -> np.ndarray:
        r = self.state[run]
        q = r.q(product.observe()) if r.plan is None else r.scores(product.observe(), product.env.state, product.e)
        if not (safe and r.safety is not None and self.beta > 0):
            return q
        qs, u = r.safety.values(product.env, generator)
        return eq25_scores(q, qs, u, self.beta)


class DeepAutoReset(NamedTuple):
    """``train.autoreset`` for the deep runner.

    Attributes:
        on: Enabled (otherwise a copy that terminates waits for the next episode).
        max_steps: Product steps after which a copy's episode is cut (0: no limit).

    """

    on: bool
    max_steps: int


def restart_ended(autoreset: DeepAutoReset, task, log: list, index: int, run, out, rows: np.ndarray, on_stop=None):
    """``train.autoreset`` for any deep run (DQN's, PPO's): count the step into each
    copy's running episode, and log (``(run, product steps, env steps, reward,
    outcome)``) and restart the copies whose episode ended with it (a terminal step, a
    time limit, or ``max_steps`` product steps); ``on_stop(rows)`` is told first.
    """
    ep = run.ep
    ep[rows, 0] += 1
    ep[rows, 1] += (out.valid & ~out.epsilon)[rows]
    ep[rows, 2] += out.reward[rows]
    ends = (out.terminated | out.truncated)[rows]
    if autoreset.max_steps:
        ends |= ep[rows, 0] >= autoreset.max_steps
    ended = rows[ends]
    if not len(ended):
        return
    if on_stop is not None:
        on_stop(ended)
    done = task.done[run.product.e[ended]]
    for row, is_done in zip(ended, done, strict=True):
        outcome = (1 if is_done else 2) if out.terminated[row] else 0
        log.append((index, int(ep[row, 0]), int(ep[row, 1]), float(ep[row, 2]), OUTCOMES[outcome]))
    run.restart_rows(ended)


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
