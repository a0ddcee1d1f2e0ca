"""Evaluating any :class:`~deepqsq.learners.base.Learner`: one greedy policy, one rule.

Every function here reads a learner through its three evaluation members and
Eq. 25 through :func:`~deepqsq.learners.scoring.eq25_scores`; ties are split as the
agent splits them (:func:`~deepqsq.learners.scoring.greedy_distribution`).

* On environments with an exact model: :func:`greedy_policy` (every run's greedy
  policy on the explicit product, for the exact evaluator), :func:`state_values`,
  :func:`greedy_table` and :func:`safety_tables` (for plots).
* On any environment: :func:`monte_carlo` (greedy rollouts from the start
  distribution) and :func:`greedy_trajectory` (one rollout, for plots).
"""

from __future__ import annotations

import numpy as np

from deepqsq.learners.scoring import eq25_scores, greedy_distribution, greedy_first
from deepqsq.rng import make_generator
from deepqsq.stats import wilson


def _all_pairs(learner) -> tuple[np.ndarray, np.ndarray]:
    n_s, n_e = learner.model.n_states, learner.task.automaton.n_states
    return np.repeat(np.arange(n_s), n_e), np.tile(np.arange(n_e), n_s)


def _mask(learner, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    return learner.task.action_mask(learner.model.available[s], e)


def product_scores(learner, run: int, s: np.ndarray, e: np.ndarray, safe: bool) -> np.ndarray:
    """float ``(n, U)``: ``Q`` of run ``run`` at the pairs ``(s, e)``; with ``safe``,
    Eq. 25 with the run's safety values as they are now.
    """
    q = learner.q_values(run, s, e)
    safety = learner.safety_model(run) if safe and learner.beta > 0 else None
    if safety is None:
        return np.asarray(q, dtype=np.float64)
    t = safety.tables()
    return eq25_scores(q, t.qs[s], t.us[s], learner.beta)


def greedy_policy(learner, product, safe: bool = False) -> np.ndarray:
    """float ``(R, n_product, U)``: each run's greedy policy on the explicit product.

    Args:
        learner: The learner (an environment with an exact model).
        product: The :class:`~deepqsq.exact.product.ExactProduct`.
        safe: ``False``: ``argmax_u Q(x, u)`` (Algorithm 1's output, line 31);
            ``True``: ``argmax_u Q(x, u) + beta Q_s(s, u)`` (Eq. 25 without exploration,
            the rule the agent acts by once exploration ends).

    """
    live = product.env_state >= 0
    s = np.where(live, product.env_state, 0)
    e = product.eldgba
    mask = _mask(learner, s, e) & live[:, None]
    return np.stack([greedy_distribution(product_scores(learner, r, s, e, safe), mask) for r in range(learner.runs)])


def state_values(learner) -> np.ndarray:
    """float ``(R, S, E)``: ``max_u Q(s, e, u)`` over available actions (0 where none
    is), or the learner's own state values where it has an optional
    ``state_values(run, s, e)`` method (:class:`~deepqsq.learners.base.Learner`; PPO:
    its critic ``V_phi``).
    """
    s, e = _all_pairs(learner)
    n_s, n_e = learner.model.n_states, learner.task.automaton.n_states
    own = getattr(learner, "state_values", None)
    if own is not None:
        return np.stack([np.asarray(own(r, s, e), dtype=float).reshape(n_s, n_e) for r in range(learner.runs)])
    mask = _mask(learner, s, e)
    out = []
    for r in range(learner.runs):
        v = np.where(mask, learner.q_values(r, s, e), -np.inf).max(axis=1)
        out.append(np.where(np.isfinite(v), v, 0.0).reshape(n_s, n_e))
    return np.stack(out)


def greedy_table(learner, run: int = 0) -> np.ndarray:
    """int ``(S, E)``: a run's greedy product action per pair (the first of tied
    actions: a plot draws one).
    """
    s, e = _all_pairs(learner)
    n_s, n_e = learner.model.n_states, learner.task.automaton.n_states
    return greedy_first(learner.q_values(run, s, e), _mask(learner, s, e)).reshape(n_s, n_e)


def safety_tables(learner, run: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's ``(V_s, max_a Q_s)`` per state (Eq. 19 and the best action's safety),
    or None without safety values.
    """
    safety = learner.safety_model(run)
    if safety is None:
        return None
    t = safety.tables()
    return t.vs.copy(), np.where(learner.model.available, t.qs, -np.inf).max(axis=1)


def _greedy_actions(scores: np.ndarray, mask: np.ndarray, ties: np.random.Generator) -> np.ndarray:
    """One greedy action per row, ties split at random as the agent splits them."""
    p = greedy_distribution(scores, mask)
    cum = np.cumsum(p, axis=1)
    u = ties.random(len(p))[:, None] * cum[:, -1:]
    return np.minimum((cum <= u).sum(axis=1), p.shape[1] - 1)


def monte_carlo(learner, episodes: int, horizon: int, seed: int = 12345, safe: bool = False) -> list[dict]:
    """Per run: ``episodes`` greedy rollouts of ``horizon`` steps from the start distribution.

    Args:
        learner: The learner.
        episodes: Rollouts per run.
        horizon: Steps per rollout.
        seed: Seeds the transitions, the tie-breaking and any sampled safety values
            (separate streams; the runs' training streams are not touched).
        safe: Act by Eq. 25 (``argmax Q + beta Q_s``) instead of ``argmax Q``.

    Returns:
        Per run: ``p_no_violation`` and ``p_round_before_violation`` (estimates with
        Wilson 95% intervals), ``mean_rounds``, ``mean_unsafe_visits``.

    """
    import torch

    from deepqsq.product.vector import VectorProduct

    results = []
    for r in range(learner.runs):
        samples = torch.Generator().manual_seed(seed)
        prod = VectorProduct(learner.rollout_env(r, episodes), learner.task)
        rng, ties = make_generator(seed), make_generator(seed + 1)
        prod.reset(np.arange(episodes), rng)
        violated = np.zeros(episodes, dtype=bool)
        round_first = np.zeros(episodes, dtype=bool)
        rounds = np.zeros(episodes)
        unsafe = np.zeros(episodes)
        active = np.ones(episodes, dtype=bool)
        for _ in range(horizon):
            actions = _greedy_actions(learner.rollout_scores(r, prod, safe, samples), prod.action_mask(), ties)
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
                "p_no_violation": wilson(int((~violated).sum()), episodes),
                "p_round_before_violation": wilson(int(round_first.sum()), episodes),
                "mean_rounds": float(rounds.mean()),
                "mean_unsafe_visits": float(unsafe.mean()),
            }
        )
    return results


def greedy_trajectory(learner, run: int, start: int, steps: int, seed: int = 0) -> np.ndarray:
    """Model states a run's greedy policy (``argmax Q``) visits from ``start``;
    ``-2 - s`` marks an ε-move in ``s`` (model environments, for plots).
    """
    import torch

    from deepqsq.product.vector import VectorProduct

    env = learner.rollout_env(run, 1)
    prod = VectorProduct(env, learner.task)
    rng, ties = make_generator(seed), make_generator(seed + 1)
    prod.reset(np.arange(1), rng)
    env.state[0] = start
    prod.e[0] = learner.task.automaton.next[learner.task.automaton.initial, env.letters()[0]]
    samples = torch.Generator().manual_seed(seed)
    out = [start]
    for _ in range(steps):
        a = _greedy_actions(learner.rollout_scores(run, prod, False, samples), prod.action_mask(), ties)
        step = prod.step(a, np.ones(1, dtype=bool), rng)
        out.append(int(env.state[0]) if not step.epsilon[0] else -2 - int(env.state[0]))
    return np.array(out)
