"""PPO over the product, as a :class:`~deepqsq.learners.base.Learner`.

Each run owns ``ppo.n_envs`` copies of the environment inside a
:class:`~deepqsq.product.vector.VectorProduct` (numpy arrays over the copies, the
same batched product the DQN runner uses), a policy and a value network, a rollout
of ``ppo.rollout_steps`` vector steps, optional learned safety values and its own
random generator (:class:`~deepqsq.ppo.run_state.PPORun`). The trainer drives all
runs through episodes of ``steps_per_episode`` vector steps exactly as it drives
DQN: all copies reset together at an episode start, a copy that terminates waits
for the next episode, and with ``train.autoreset`` a copy whose episode ends starts
a new one at once (the finished one goes to ``episodes.csv``). A run updates
whenever its rollout is full, whatever the episode boundaries; an episode's end
cuts the trajectories of the copies it restarts (they bootstrap from the value of
the state they stood in).

Evaluation reads the policy through the learner contract:

* ``q_values(run, s, e)`` returns the policy network's masked log-probabilities
  ``log pi(u | x)`` (``-inf`` off ``U(x)``): the greedy policy of the exact
  evaluator is ``argmax_u pi(u | x)``, the mode of the policy without the safety
  values' offset;
* ``rollout_scores`` returns the same for Monte Carlo rollouts, and with ``safe``
  Eq. 25 on them, ``log pi(u | x) + beta Q_s(s, u)``: the mode of the policy the run
  samples from during training (docs/ppo.md, "Safety values on the policy");
* ``state_values`` is the critic ``V_phi``: ``summary.json``'s ``value_error`` and
  ``values_start_mean`` compare it with Pmax;
* ``safety_model`` is the learned safety model on grids, as for DQN.
"""

from __future__ import annotations

import numpy as np
import torch

from deepqsq.deep.run_state import episode_stats
from deepqsq.deep.runner import DeepAutoReset, _device, restart_ended
from deepqsq.explore.explorer import CategoricalExplorer, Explorer
from deepqsq.learners.scoring import eq25_scores
from deepqsq.ppo.run_state import PPORun
from deepqsq.ppo.update import update


class PPORunner:
    """PPO (optionally with learned safety values on the policy) for ``runs`` runs.

    Args:
        env: The made environment (its batched version is built per run).
        task: The task.
        config: The configuration (sections ``ppo``, ``safety``, ``train``).
        explorer: Draws each action from the policy's probabilities
            (:class:`~deepqsq.explore.explorer.Explorer` taking probabilities);
            default :class:`~deepqsq.explore.explorer.CategoricalExplorer`. A value
            selector (what :func:`~deepqsq.training.run.prepare` builds for the
            other learners) is not an explorer and is replaced by the default.

    """

    def __init__(self, env, task, config, explorer: Explorer | None = None) -> None:
        if not isinstance(explorer, Explorer) or explorer.takes != "probabilities":
            explorer = CategoricalExplorer()
        self.task, self.config, self.explorer = task, config, explorer
        self.runs = config.train.runs
        self.device = _device(config.ppo.device)
        from deepqsq.contract import describe

        self.model = describe(env).model
        self.beta = float(config.safety.beta) if config.safety.enabled else 0.0
        self.state = [PPORun(env, task, config, config.train.seed + r, self.device, explorer) for r in range(self.runs)]
        self.n_actions = self.state[0].product.n_actions
        self.autoreset = DeepAutoReset(bool(config.train.autoreset), int(config.train.max_episode_steps))
        self._log: list[tuple[int, int, int, float, str]] = []

    # ------------------------------------------------------------ training
    def warm_up(self) -> None:
        """Compile the Eq. 25 kernel the safety offset uses."""
        eq25_scores(np.zeros((1, self.n_actions)), np.zeros((1, self.n_actions)), np.zeros(1), 0.0)

    def begin_episode(self, episode: int) -> None:
        for run in self.state:
            run.reset(keep_going=self.autoreset.on and run.started)

    def advance(self, steps: int) -> None:
        for _ in range(steps):
            for index, run in enumerate(self.state):
                out, rows = run.collect_step()
                if self.autoreset.on:
                    self._restart_ended(index, run, out, rows)
                if run.rollout.full:
                    run.last_update = update(run, self.config.ppo)

    def _restart_ended(self, index: int, run: PPORun, out, rows: np.ndarray) -> None:
        """Log and restart the copies of ``run`` whose episode ended with this step."""
        restart_ended(self.autoreset, self.task, self._log, index, run, out, rows)

    def episode_log(self) -> list[tuple[int, int, int, float, str]]:
        """The episodes finished since the last call (``train.autoreset``), as
        :meth:`deepqsq.deep.runner.DQNRunner.episode_log` reports them.
        """
        taken, self._log = self._log, []
        return taken

    def end_episode(self) -> dict[str, np.ndarray]:
        return episode_stats(self.state, 0.0)

    def state_dict(self) -> dict:
        return {"runs": [r.state_dict() for r in self.state], "log": list(self._log)}

    def load_state_dict(self, d: dict) -> None:
        self._log = list(d.get("log", []))
        for r, s in zip(self.state, d["runs"], strict=True):
            r.load_state_dict(s)

    # ---------------------------------------------------------- evaluation
    def q_values(self, run: int, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``log pi(u | x)`` of run ``run``'s policy network at model states ``s`` and
        E-LDGBA states ``e`` (``-inf`` off ``U(x)``; without the safety offset).
        """
        r = self.state[run]
        mask = self.task.action_mask(self.model.available[s], e)
        return r.log_probs(r.product.observe(e, r.env.table[s]), mask)

    def state_values(self, run: int, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """float ``(n,)``: run ``run``'s critic ``V_phi(x)`` at model states ``s`` and
        E-LDGBA states ``e`` (what ``value_error`` and ``values_start_mean`` in
        ``summary.json`` compare with Pmax).
        """
        r = self.state[run]
        return r.value(r.product.observe(e, r.env.table[s])).astype(float)

    def safety_model(self, run: int):
        """The run's learned safety values where they have a table form (grids), else None."""
        safety = self.state[run].safety
        return safety if safety is not None and safety.kind == "grid" else None

    def rollout_env(self, run: int, n: int):
        """``n`` fresh copies; for a Box environment action wrapped in
        :class:`GreedyBoxActions`, which moves by the policy's squashed mean.
        """
        env = self.state[run].env.resized(n)
        return GreedyBoxActions(env) if self.state[run].box else env

    def rollout_scores(self, run: int, product, safe: bool, generator: torch.Generator) -> np.ndarray:
        """``log pi(u | x)`` in the current rows of ``product``; with ``safe``, plus
        ``beta Q_s`` (Eq. 25 on the log-probabilities: the mode of the training policy).
        """
        r = self.state[run]
        obs = product.observe()
        logp = r.log_probs(obs, product.action_mask())
        if isinstance(product.env, GreedyBoxActions):
            product.env.pending = r.greedy_env_action(obs)
        if not (safe and r.safety is not None and self.beta > 0):
            return logp
        qs, u = r.safety.values(product.env, generator)
        return eq25_scores(logp, qs, u, self.beta)


class GreedyBoxActions:
    """A batched environment with a Box action whose moves take the values the policy
    set last (:attr:`pending`, written by :meth:`PPORunner.rollout_scores`: the
    squashed Gaussian mean ``tanh(mu(x))``), so that the shared evaluation rollouts
    (:func:`deepqsq.learners.evaluation.monte_carlo`), which choose only the discrete
    product action, move it by the greedy continuous action.
    """

    def __init__(self, env) -> None:
        self.env = env
        self.pending = np.zeros((env.n, env.action_dim))

    def __getattr__(self, name: str):
        return getattr(self.env, name)

    def step(self, actions, rows, rng, env_actions=None) -> None:
        self.env.step(actions, rows, rng, self.pending if env_actions is None else env_actions)
