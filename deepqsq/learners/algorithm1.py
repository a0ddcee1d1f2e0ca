"""Algorithm 1 (safe Q-learning, and QSQ-learning with the quantum selector) for many
runs at once: the tabular speed path.

:func:`run_steps` is the inner loop of Algorithm 1, compiled with numba and
written as the algorithm reads, for each run in turn: build the available actions
``U(x)``, score them with ``Q + beta Q_s`` (Eq. 25), select (ε-greedy or another
selector), take the product step (Definition 4, Eq. 11-15), update ``Q`` (Eq. 24), then
the counts and safety status (Eq. 17-18, 21) and, with local updates, ``Q_s``. Blocks
of runs go through it in parallel threads (:func:`deepqsq.jit.over_runs`).
:class:`TabularRunner` owns the tables and random streams of all runs and implements
the :class:`~deepqsq.learners.base.Learner` protocol the trainer drives.

Randomness: run ``r`` draws from its own generator, seeded with ``seed + r``: two
uniforms per episode reset (start state, label noise) and, per step, one for the
action selection, one for the transition, a second one for the selection when the
selector needs it (quantum) and one for the label noise when the sensor is noisy,
whether or not they are used. So a run gives the same result alone or inside a batch, and a run interrupted
and resumed gives the same result as an uninterrupted one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from deepqsq.config.schema import Config
from deepqsq.explore.selectors import Selector, select_one, uniform_available
from deepqsq.jit import compile_notice, over_runs
from deepqsq.learners.bonus import NONE, BonusParams, bonus_params, bonus_update, new_intrinsic
from deepqsq.learners.planning import plan
from deepqsq.learners.scoring import eq25_row, eq25_scores
from deepqsq.learners.tabular import LEARNING_RATES, QTable, new_table, q_update
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.batch_env import ModelBatchEnv
from deepqsq.product.kernels import ProductTables, product_tables, shaping_step, start_run, step_run
from deepqsq.product.task import Task
from deepqsq.rng import make_generator
from deepqsq.safety.tabular import (
    MODES,
    SafetyArrays,
    SafetyParams,
    TabularSafety,
    local_values,
    new_arrays,
    observe_status,
    observe_transition,
    recompute,
    shield_mask,
    shield_quantile,
)

RESET_UNIFORMS = 2
OUTCOMES = ("cut", "done", "failed")
"""How a ``train.autoreset`` episode ended: cut at ``train.max_episode_steps``, the task
done (``task.on_accept: terminate``), or another terminal step (a rejecting sink under
``task.on_violation: terminate``)."""
COMPILE_SECONDS = 10
"""About how long the tabular kernels of one configuration take to compile (the line
:meth:`TabularRunner.warm_up` prints on a cache miss)."""
SELECT, TRANSITION = 0, 1  # columns of the per-step uniforms; then the selector's second and the noise

# Per-episode accumulators (columns of RunState.acc).
RETURN, DISC_RETURN, DISC, STEPS, ENV_STEPS, UNSAFE, ROUNDS, ACCEPTING, VIOLATION_STEPS = range(9)
N_ACC = 9


class RunState(NamedTuple):
    """The runs' current product states and episode accumulators.

    Attributes:
        s, e: int64 ``(R,)``: environment and E-LDGBA state.
        tphi: bool ``(R, E)``: shaping frontier.
        active: bool ``(R,)``: still in the episode (False after a terminating step).
        acc: float64 ``(R, N_ACC)``: per-episode sums (see the column constants).
        sub: float64 ``(R, 4)``: with ``train.autoreset``, the running sub-episode's
            product steps, env steps, reward and whether the task was done.

    """

    s: np.ndarray
    e: np.ndarray
    tphi: np.ndarray
    active: np.ndarray
    acc: np.ndarray
    sub: np.ndarray


class AutoReset(NamedTuple):
    """``train.autoreset``: a run whose sub-episode ends (a terminal step, or
    ``max_steps`` product steps) starts a new one at once from a fresh start state, and
    the finished one is logged (the benchmark's episodes, :meth:`TabularRunner.episode_log`).

    Attributes:
        on: Enabled (otherwise a terminal step ends the run's episode, as before).
        max_steps: Product steps after which a sub-episode is cut (0: no limit).
        col: The first of the two uniform columns of a reset (start state, label noise).
        initial_cum: float64 ``(S,)``: the cumulative start distribution.

    """

    on: bool
    max_steps: int
    col: int
    initial_cum: np.ndarray


@njit(cache=True, inline="always")
def fill_mask(available: np.ndarray, eps_next: np.ndarray, s: int, e: int, mask: np.ndarray) -> None:
    """``U(x)`` for ``x = (s, e)``: the env's available actions and the ε-actions."""
    n_env = available.shape[1]
    for a in range(n_env):
        mask[a] = available[s, a]
    for k in range(mask.shape[0] - n_env):
        mask[n_env + k] = eps_next[e, k] >= 0


@njit(cache=True)
def reset_runs(T: ProductTables, S: SafetyArrays, SP: SafetyParams, st: RunState, initial_cum, u) -> None:
    """Start an episode in every run: sample ``s0``, enter ``(s0, delta(q0, L(s0)))``,
    observe ``s0``'s safety status, clear the accumulators.
    """
    for r in range(st.s.shape[0]):
        k = 0
        while initial_cum[k] <= u[r, 0]:
            k += 1
        st.s[r] = k
        st.e[r] = start_run(T, k, st.tphi, r)
        st.active[r] = True
        observe_status(S.us, S.ns, SP.noisy, SP.label_noise, r, k, T.unsafe[k], u[r, 1])
        st.acc[r, :] = 0.0
        st.acc[r, DISC] = 1.0


@njit(cache=True, inline="always")
def counterfactual_updates(
    T: ProductTables,
    Q: QTable,
    X: BonusParams,
    qi: np.ndarray,
    r: int,
    s: int,
    e: int,
    a: int,
    s1: int,
    is_eps: bool,
    mask1: np.ndarray,
    nsa: np.ndarray,
) -> None:
    """``agent.counterfactual``: what run ``r``'s step ``(s, e) --a--> (s1, .)`` teaches
    about the other automaton states. An environment move ``s --a--> s1`` is learned
    (Eq. 24) in every other live E-LDGBA state ``e_c`` with the automaton's own successor
    ``delta(e_c, L(s1))``, reward and discount (Eq. 11-12); and every ε-move a live state
    offers in ``s1`` is learned (the environment does not move, no reward, ``gamma_F``).
    Shaping rewards are not relabelled (they depend on the run's own frontier).
    """
    q, count, lr_mode, alpha = Q.q, Q.count, Q.lr_mode, Q.alpha
    available, eps_next, sink, terminal = T.available, T.eps_next, T.sink, T.terminal
    n_env = available.shape[1]
    bonus_on = X.kind != NONE
    if not is_eps:
        letter = T.letters[s1]
        for ec in range(T.next.shape[0]):
            if ec == e or sink[ec] or terminal[ec]:
                continue
            ec1 = T.next[ec, letter]
            fill_mask(available, eps_next, s1, ec1, mask1)
            term = terminal[ec1]
            q_update(
                q,
                count,
                lr_mode,
                alpha,
                r,
                s,
                ec,
                a,
                T.reward[ec, letter],
                T.discount[ec, letter],
                s1,
                ec1,
                term,
                mask1,
            )
            if bonus_on:
                bonus_update(
                    qi, count, nsa, lr_mode, alpha, X.scale, X.gamma, X.env_key, r, s, ec, a, True, s1, ec1, term, mask1
                )
    for ec in range(T.next.shape[0]):
        if sink[ec]:
            continue
        for k in range(eps_next.shape[1]):
            t = eps_next[ec, k]
            if t < 0:
                continue
            fill_mask(available, eps_next, s1, t, mask1)
            q_update(q, count, lr_mode, alpha, r, s1, ec, n_env + k, 0.0, T.gamma_F, s1, t, False, mask1)
            if bonus_on:
                bonus_update(
                    qi,
                    count,
                    nsa,
                    lr_mode,
                    alpha,
                    X.scale,
                    X.gamma,
                    X.env_key,
                    r,
                    s1,
                    ec,
                    n_env + k,
                    False,
                    s1,
                    t,
                    False,
                    mask1,
                )


@njit(cache=True, nogil=True)
def run_steps(
    lo: int,
    hi: int,
    T: ProductTables,
    Q: QTable,
    S: SafetyArrays,
    SP: SafetyParams,
    X: BonusParams,
    qi: np.ndarray,
    sel_kind: int,
    sel_param: float,
    sel_table: np.ndarray,
    paper_eps: bool,
    st: RunState,
    u: np.ndarray,
    col_select2: int,
    col_noise: int,
    ar: AutoReset,
    log: np.ndarray,
    n_log: np.ndarray,
) -> None:
    """Advance runs ``lo`` to ``hi - 1`` by ``u.shape[1]`` steps of Algorithm 1 (each run
    only touches its own rows: :func:`deepqsq.jit.over_runs` calls blocks of runs in
    parallel threads).

    Args:
        lo, hi: The block of runs.
        T: Product tables.
        Q: Q-table (Eq. 24).
        S, SP: Safety tables and parameters (Eq. 17-21).
        X: Counterfactual updates and the exploration bonus
            (:mod:`deepqsq.learners.bonus`).
        qi: ``Q_int`` (a placeholder without a bonus).
        sel_kind, sel_param, sel_table: The selector, its parameter and table for this episode.
        paper_eps: Take an ε-action whenever one is available (Alg. 1 line 18).
        st: Run states, updated in place.
        u: float64 ``(R, n, k)`` uniforms: selection, transition, then optional columns.
        col_select2, col_noise: Columns of ``u`` with the selector's second uniform and
            the label-noise uniform, -1 where there is none.
        ar: Automatic resets (:class:`AutoReset`).
        log: float64 ``(R, n, 4)``: with ``ar.on``, the sub-episodes that end here
            (product steps, env steps, reward, outcome: 1 the task done, 2 another
            terminal step, 0 cut at ``ar.max_steps``), ``n_log[r]`` rows per run, written.
        n_log: int64 ``(R,)``: rows of ``log`` per run (counted from its value on entry).

    """
    # Named-tuple fields are read once here: numba runs the loop much faster on
    # plain local arrays than on repeated field accesses.
    q, count, lr_mode, alpha = Q.q, Q.count, Q.lr_mode, Q.alpha
    us, ns, qs, succ, cnt, nsa, vs, w_h = S.us, S.ns, S.qs, S.succ, S.cnt, S.nsa, S.vs, S.w
    mode, horizon, shield, shield_z = SP.mode, SP.horizon, SP.shield, SP.shield_z
    safety_on, beta, noisy, label_noise, local = SP.enabled, SP.beta, SP.noisy, SP.label_noise, SP.local
    available, eps_next, unsafe, violation = T.available, T.eps_next, T.unsafe, T.violation
    shaping, terminal_e = T.shaping, T.terminal
    bonus_on, scale, gamma_i, env_key, counterfactual = X.kind != NONE, X.scale, X.gamma, X.env_key, X.counterfactual
    state, eldgba, active, acc, tphi, sub = st.s, st.e, st.active, st.acc, st.tphi, st.sub
    done_e = T.done
    n_act = q.shape[3]
    n_env = available.shape[1]
    # Runs are independent: each advances through the chunk on its own.
    for r in range(lo, hi):
        mask = np.empty(n_act, dtype=np.bool_)
        mask1 = np.empty(n_act, dtype=np.bool_)
        allowed = np.empty(n_act, dtype=np.bool_)
        scores = np.empty(n_act)
        for t in range(u.shape[1]):
            if not active[r]:
                continue
            s = state[r]
            e = eldgba[r]
            fill_mask(available, eps_next, s, e, mask)
            # Eq. 25: argmax Q(x, u) + beta Q_s(s, u); an ε-action keeps s: Q_s = u_s(s).
            if safety_on:
                eq25_row(q[r, s, e], qs[r, s], us[r, s], beta, scores)
            else:
                for a in range(n_act):
                    scores[a] = q[r, s, e, a]
            if bonus_on:  # the exploration bonus: Q + beta Q_s + Q_int
                for a in range(n_act):
                    scores[a] += qi[r, s, e, a]
            a = -1
            if paper_eps:  # Algorithm 1 line 18: an ε-action whenever one is available
                for k in range(n_act):
                    mask1[k] = mask[k] and k >= n_env
                a = uniform_available(mask1, u[r, t, SELECT])
            if a < 0:
                u2 = u[r, t, col_select2] if col_select2 >= 0 else 0.0
                choosable = mask
                if shield > 0.0:  # safety.shield: known-unsafe moves are not selectable
                    shield_mask(succ, cnt, nsa, us, r, s, n_env, shield, shield_z, mask, allowed)
                    choosable = allowed
                a = select_one(sel_kind, sel_param, scores, choosable, u[r, t, SELECT], u2, sel_table)
            # Definition 4: the product step; Eq. 11-13: reward and discount.
            s1, e1, reward, discount, accepting, completed, is_eps, valid = step_run(T, s, e, a, u[r, t, TRANSITION])
            if shaping and not is_eps:
                reward += shaping_step(T, tphi, r, accepting, completed, e1)
            terminal = terminal_e[e1] and not is_eps
            # Eq. 24.
            fill_mask(available, eps_next, s1, e1, mask1)
            q_update(q, count, lr_mode, alpha, r, s, e, a, reward, discount, s1, e1, terminal, mask1)
            # Eq. 17-18 / 21, and the local update of Q_s.
            if not is_eps:
                observe_transition(succ, cnt, nsa, r, s, a, s1)
                noise_u = u[r, t, col_noise] if col_noise >= 0 else 1.0
                observe_status(us, ns, noisy, label_noise, r, s1, unsafe[s1], noise_u)
                if local:
                    local_values(succ, cnt, nsa, us, vs, qs, w_h, mode, horizon, r, s, a, available)
            if bonus_on:
                moved = not is_eps
                bonus_update(
                    qi, count, nsa, lr_mode, alpha, scale, gamma_i, env_key, r, s, e, a, moved, s1, e1, terminal, mask1
                )
            if counterfactual:
                counterfactual_updates(T, Q, X, qi, r, s, e, a, s1, is_eps, mask1, nsa)
            acc[r, RETURN] += reward
            acc[r, DISC_RETURN] += acc[r, DISC] * reward
            acc[r, DISC] *= discount
            acc[r, STEPS] += 1
            if not is_eps:
                acc[r, ENV_STEPS] += 1
                if unsafe[s1]:
                    acc[r, UNSAFE] += 1
            if completed:
                acc[r, ROUNDS] += 1
            if accepting:
                acc[r, ACCEPTING] += 1
            if violation[e1]:
                acc[r, VIOLATION_STEPS] += 1
            state[r] = s1
            eldgba[r] = e1
            if ar.on:
                sub[r, 0] += 1
                sub[r, 1] += 0.0 if is_eps else 1.0
                sub[r, 2] += reward
                if terminal or (ar.max_steps > 0 and sub[r, 0] >= ar.max_steps):
                    k = n_log[r]
                    log[r, k, 0] = sub[r, 0]
                    log[r, k, 1] = sub[r, 1]
                    log[r, k, 2] = sub[r, 2]
                    log[r, k, 3] = (1.0 if done_e[e1] else 2.0) if terminal else 0.0
                    n_log[r] = k + 1
                    for j in range(4):
                        sub[r, j] = 0.0
                    k0 = 0
                    while ar.initial_cum[k0] <= u[r, t, ar.col]:
                        k0 += 1
                    state[r] = k0
                    eldgba[r] = start_run(T, k0, tphi, r)
                    observe_status(us, ns, noisy, label_noise, r, k0, unsafe[k0], u[r, t, ar.col + 1])
                    acc[r, DISC] = 1.0
                continue
            if terminal:
                active[r] = False


class TabularRunner:
    """Algorithm 1 for ``runs`` independent runs in lockstep.

    Args:
        model: The environment's exact model.
        task: The task.
        config: The configuration (agent, explore, safety, train sections).
        selector: The action selector.
        label_noise: Probability that an observed safety status is flipped (a noisy
            sensor; the environment's ``label_noise`` option).

    """

    def __init__(self, model: ExplicitMDP, task: Task, config: Config, selector: Selector, label_noise: float = 0.0):
        self.model, self.task, self.config, self.selector = model, task, config, selector
        self.beta = float(config.safety.beta) if config.safety.enabled else 0.0
        runs = config.train.runs
        self.runs = runs
        self.tables = product_tables(model, task)
        n_e = task.automaton.n_states
        n_u = model.n_actions + task.automaton.n_eps
        agent = config.agent
        self.q = new_table(
            runs,
            model.n_states,
            n_e,
            n_u,
            LEARNING_RATES[agent.learning_rate],
            agent.alpha,
            agent.q_init,
            known_zero=self.tables.sink | self.tables.terminal,
        )
        self.bonus = bonus_params(config)
        self.q_int = new_intrinsic(runs, model.n_states, n_e, n_u, self.bonus)
        slots = self.tables.nxt.shape[2]
        self.safety = new_arrays(runs, model.n_states, model.n_actions, slots)
        sc = config.safety
        self.safety_params = SafetyParams(
            enabled=bool(sc.enabled),
            beta=float(sc.beta),
            mode=MODES[sc.mode],
            horizon=int(sc.horizon),
            local=sc.update == "local",
            noisy=bool(sc.noisy_labels),
            label_noise=float(label_noise),
            shield=float(sc.shield),
            shield_z=shield_quantile(sc.shield_confidence),
        )
        self.paper_eps = agent.epsilon_actions == "paper"
        self.planning_sweeps = int(agent.planning_sweeps)
        self.state = RunState(
            s=np.zeros(runs, dtype=np.int64),
            e=np.zeros(runs, dtype=np.int64),
            tphi=np.zeros((runs, n_e), dtype=np.bool_),
            active=np.zeros(runs, dtype=np.bool_),
            acc=np.zeros((runs, N_ACC)),
            sub=np.zeros((runs, 4)),
        )
        self.generators = [make_generator(config.train.seed + r) for r in range(runs)]
        cum = np.cumsum(model.initial)
        cum[-1] = np.inf
        self._initial_cum = cum
        self._param = 0.0
        self._value_start = np.zeros(runs)
        # Uniform columns per step: selection, transition, [selection 2], [label noise].
        self._col_select2 = 2 if selector.n_uniforms > 1 else -1
        self._col_noise = 2 + (selector.n_uniforms > 1) if label_noise > 0 else -1
        self._n_uniforms = 2 + (selector.n_uniforms > 1) + (label_noise > 0)
        tc = config.train
        self.autoreset = AutoReset(bool(tc.autoreset), int(tc.max_episode_steps), self._n_uniforms, cum)
        if tc.autoreset:
            self._n_uniforms += 2  # a reset's start state and label noise
        self._log: list[tuple[int, int, int, float, str]] = []
        self._started = False
        self._sel_table = selector.table(selector.parameter(1), n_u)

    # ------------------------------------------------------------ protocol
    def warm_up(self) -> None:
        """Compile the kernels this configuration uses (numba; cached on disk after the
        first use, with a line on stderr while they compile) without touching the runs'
        tables or random streams.
        """
        scratch = RunState(*(a.copy() for a in self.state))
        safety = SafetyArrays(*(a.copy() for a in self.safety))
        q = self.q._replace(q=self.q.q.copy(), count=self.q.count.copy())
        q_int = self.q_int.copy()
        with compile_notice("the tabular kernels", COMPILE_SECONDS):
            reset_runs(
                self.tables,
                safety,
                self.safety_params,
                scratch,
                self._initial_cum,
                np.zeros((self.runs, RESET_UNIFORMS)),
            )
            recompute(safety, self.safety_params, self.model.available)
            if self.planning_sweeps:
                plan(self.tables, q, safety, 1)
            run_steps(
                0,
                self.runs,
                self.tables,
                q,
                safety,
                self.safety_params,
                self.bonus,
                q_int,
                self.selector.kind,
                0.0,
                self._sel_table,
                self.paper_eps,
                scratch,
                np.zeros((self.runs, 1, self._n_uniforms)),
                self._col_select2,
                self._col_noise,
                self.autoreset,
                np.zeros((self.runs, 1, 4)),
                np.zeros(self.runs, dtype=np.int64),
            )

    def begin_episode(self, episode: int) -> None:
        """Global safety update (Algorithm 1 line 14), planning on the learned model
        (``agent.planning_sweeps``), ε for the episode, reset.
        """
        sp = self.safety_params
        if sp.enabled and (not sp.local or sp.mode == MODES["horizon"]):
            recompute(self.safety, sp, self.model.available)
        if self.planning_sweeps:
            plan(self.tables, self.q, self.safety, self.planning_sweeps)
        self._param = self.selector.parameter(episode)
        self._sel_table = self.selector.table(self._param, self.q.q.shape[3])
        if self.autoreset.on and self._started:  # the runs go on; only the episode's sums restart
            self.state.acc[:] = 0.0
            self.state.acc[:, DISC] = 1.0
        else:
            u = np.stack([g.random(RESET_UNIFORMS) for g in self.generators])
            reset_runs(self.tables, self.safety, sp, self.state, self._initial_cum, u)
            self._started = True
        self._value_start = self.start_values()

    def advance(self, steps: int) -> None:
        """``steps`` steps of every active run."""
        u = np.empty((self.runs, steps, self._n_uniforms))
        for g, row in zip(self.generators, u, strict=True):
            g.random(out=row)
        on = self.autoreset.on
        log = np.zeros((self.runs, steps if on else 1, 4))
        n_log = np.zeros(self.runs, dtype=np.int64)
        over_runs(
            run_steps,
            self.runs,
            self.tables,
            self.q,
            self.safety,
            self.safety_params,
            self.bonus,
            self.q_int,
            self.selector.kind,
            self._param,
            self._sel_table,
            self.paper_eps,
            self.state,
            u,
            self._col_select2,
            self._col_noise,
            self.autoreset,
            log,
            n_log,
        )
        if on:
            for r in range(self.runs):
                for k in range(n_log[r]):
                    steps_k, env_k, reward, outcome = log[r, k]
                    self._log.append((r, int(steps_k), int(env_k), float(reward), OUTCOMES[int(outcome)]))

    def episode_log(self) -> list[tuple[int, int, int, float, str]]:
        """The sub-episodes finished since the last call (``train.autoreset``), in the
        order each run finished them: ``(run, product steps, env steps, reward, outcome)``,
        the outcome one of :data:`OUTCOMES`.
        """
        out, self._log = self._log, []
        return out

    def end_episode(self) -> dict[str, np.ndarray]:
        """Per-run statistics of the episode just finished."""
        acc = self.state.acc
        return {
            "copies": np.ones(self.runs, dtype=np.int64),
            "return": acc[:, RETURN].copy(),
            "discounted_return": acc[:, DISC_RETURN].copy(),
            "steps": acc[:, STEPS].astype(np.int64),
            "env_steps": acc[:, ENV_STEPS].astype(np.int64),
            "unsafe_visits": acc[:, UNSAFE].astype(np.int64),
            "rounds": acc[:, ROUNDS].astype(np.int64),
            "accepting": acc[:, ACCEPTING].astype(np.int64),
            "violated": self.task.automaton.violation[self.state.e].astype(np.int64),
            "violation_steps": acc[:, VIOLATION_STEPS].astype(np.int64),
            "value_start": self._value_start.copy(),
            "explore": np.full(self.runs, self._param),
        }

    def start_values(self) -> np.ndarray:
        """``U(x0) = max_u Q(x0, u)`` at each run's current state (before it moves)."""
        s, e = self.state.s, self.state.e
        q = self.q.q[np.arange(self.runs), s, e]
        mask = self._mask(s, e)
        return np.where(mask, q, -np.inf).max(axis=1)

    def _mask(self, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        return self.task.action_mask(self.model.available[s], e)

    # ------------------------------------------------------- evaluation
    def q_values(self, run: int, s: np.ndarray, e: np.ndarray) -> np.ndarray:
        """float ``(n, U)``: the run's ``Q((s, e), u)``."""
        return self.q.q[run, s, e]

    def safety_model(self, run: int) -> TabularSafety | None:
        """The run's count-based safety values (None with safety values off)."""
        if not self.safety_params.enabled:
            return None
        return TabularSafety(self.safety, self.safety_params, self.model.available, run)

    def rollout_env(self, run: int, n: int) -> ModelBatchEnv:
        """``n`` copies of the model (the table needs no features)."""
        return ModelBatchEnv(self.model, self.task.ldgba.aps, self.task.unsafe, n, np.zeros((self.model.n_states, 0)))

    def rollout_scores(self, run: int, product, safe: bool, generator) -> np.ndarray:
        """``Q`` (or Eq. 25) at the rollout rows' product states."""
        s, e = product.env.state, product.e
        q = self.q.q[run, s, e]
        if not (safe and self.beta > 0):
            return q
        tables = self.safety_model(run).tables()
        return eq25_scores(q, tables.qs[s], tables.us[s], self.beta)

    # ------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""
        return {
            "q": self.q.q.copy(),
            "count": self.q.count.copy(),
            "q_int": self.q_int.copy(),
            "safety": {k: v.copy() for k, v in self.safety._asdict().items()},
            "state": {k: v.copy() for k, v in self.state._asdict().items()},
            "generators": [g.bit_generator.state for g in self.generators],
            "param": self._param,
            "value_start": self._value_start.copy(),
            "log": list(self._log),
            "started": self._started,
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore :meth:`state_dict`."""
        self.q.q[...] = d["q"]
        self.q.count[...] = d["count"]
        self.q_int[...] = d["q_int"]
        for k, v in d["safety"].items():
            getattr(self.safety, k)[...] = v
        for k, v in d["state"].items():
            getattr(self.state, k)[...] = v
        for g, s in zip(self.generators, d["generators"], strict=True):
            g.bit_generator.state = s
        self._param = d["param"]
        self._value_start = d["value_start"].copy()
        self._log = list(d.get("log", []))
        self._started = bool(d.get("started", True))
