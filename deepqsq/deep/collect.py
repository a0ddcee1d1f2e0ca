"""Collection: one vector step of a deep run (act, step the product, store, count).

Per step of a run: the network input of every copy; ``Q`` from the online network
(with a plan, the planned values on the cells entered: :meth:`DeepRun.scores`);
with learned safety values the Eq. 25 scores ``Q + beta Q_s``
(:func:`~deepqsq.learners.scoring.eq25_scores`), plus ``Q_int`` with a novelty bonus
(:mod:`deepqsq.deep.novelty`); the selector (ε-greedy, Boltzmann or
quantum: the compiled ``select_batch`` the tabular kernel also uses); the product
step; the transitions into the replay buffer (and, with ``agent.counterfactual``, the
relabelled ones, :mod:`deepqsq.deep.relabel`; with ``dqn.n_step > 1`` the moves go
through :class:`~deepqsq.deep.nstep.NStepQueue` instead); the episode metrics.

Randomness, per step and run: two uniforms per copy for the selection, then the
product step's draws, all from the run's own generator.
"""

from __future__ import annotations

import numpy as np

from deepqsq.deep.relabel import store_counterfactual
from deepqsq.deep.run_state import DeepRun, count_step
from deepqsq.explore.selectors import select_batch, select_rows
from deepqsq.learners.scoring import eq25_scores
from deepqsq.product.vector import VectorStep


def collect_step(run: DeepRun, selector, param: float, table: np.ndarray, beta: float, live_e, counterfactual: bool):
    """Advance every active copy of ``run`` by one product step and store it.

    Args:
        run: The run.
        selector: The action selector (its ``kind``).
        param, table: The selector's parameter and table for this episode (with
            ``explore.copy_spread``, ``param`` times each copy's factor, ``run.ladder``).
        beta: The weight of the safety values (Eq. 25).
        live_e: int ``(k,)``: the non-sink E-LDGBA states (counterfactual relabelling).
        counterfactual: Store the relabelled transitions too.

    Returns:
        The :class:`~deepqsq.product.vector.VectorStep` and the rows that were active.

    """
    prod, env = run.product, run.env
    obs = prod.observe()
    mask = prod.action_mask()
    scores = run.scores(obs)
    if run.q_int is not None:
        scores = scores + run.q_intrinsic(obs)  # the novelty value (bonus.kind: rnd)
    if run.safety is not None and beta > 0:
        qs, u = run.safety.values()
        scores = eq25_scores(scores, qs, u, beta)
    uniforms = run.rng.random((env.n, 2))
    if run.ladder is None:
        actions = select_batch(selector.kind, param, scores, mask, uniforms, table)
    else:  # explore.copy_spread: each copy its own ε
        actions = select_rows(selector.kind, np.minimum(param * run.ladder, 1.0), scores, mask, uniforms, table)
    e0 = prod.e.copy()
    before = env.snapshot() if run.safety is not None else None  # learned safety values: a geometry
    feats0 = env.features().copy()
    active = run.active.copy()
    out = prod.step(actions, active, run.rng)
    rows = np.flatnonzero(active)
    move = out.valid & ~out.epsilon
    if run.bound is not None:  # dqn.return_bound: the letters the episode's returns follow
        moved_rows = rows[move[rows]]
        run.bound.moved(moved_rows, env.letters()[moved_rows], e0[moved_rows])
    if run.plan is not None:
        run.plan.see(env.state[rows])
    if run.safety is not None and run.safety.observed:  # grids only (safety.observed)
        run.safety.see(env.state[rows], ~env.unsafe()[rows])
    queue = run.nstep
    if queue is not None:  # dqn.n_step > 1: the moves wait for the steps after them
        queue.record(prod, feats0, e0, actions, move & active, out.terminated | out.truncated)
        rows1 = rows[~move[rows]]
    else:
        rows1 = rows
    next_obs, next_mask = prod.observe()[rows1], prod.action_mask()[rows1]
    positions = _store(run, obs[rows1], actions[rows1], out, rows1, next_obs, next_mask, move[rows1], before)
    if run.bound is not None and queue is None:
        moved1 = move[rows1]
        noted = rows1[moved1]
        run.bound.note(run.buffer, positions[moved1], noted, *run.bound.tags(noted), e0[noted])
    if counterfactual:
        bound = run.bound if queue is None else None
        store_counterfactual(run.buffer, prod, live_e, feats0, e0, actions, rows, move, queue is None, bound)
    count_step(run, out, rows, active, move)
    return out, rows


def displacement(env, before: dict | None, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the safety networks learn from, for ``rows``: ``(displacement vectors
    (m, 2), displacement classes (m,))`` since the snapshot ``before``, as the batched
    environment's geometry says (:meth:`moves_since`: classes on grids, vectors in the
    navigation world); zeros without a snapshot or a geometry.
    """
    moves = getattr(env, "moves_since", None)
    if before is None or moves is None:
        m = len(rows)
        return np.zeros((m, 2), np.float32), np.zeros(m, np.int64)
    return moves(before, rows)


def _store(run: DeepRun, obs, actions, out: VectorStep, rows, next_obs, next_mask, move, before) -> np.ndarray:
    """Store the moves of ``rows``; what the learned safety values train on (displacement,
    safety status entered) only where the run learns them (no other part reads it).
    """
    fields = {}
    if run.safety is not None:
        disp, disp_class = displacement(run.env, before, rows)
        safe_next = (~run.env.unsafe()[rows]).astype(np.float32)
        fields = {"displacement": disp, "disp_class": disp_class, "safe_next": safe_next}
    return run.buffer.add(
        obs=obs,
        action=actions,
        reward=out.reward[rows],
        discount=out.discount[rows],
        next_obs=next_obs,
        next_mask=next_mask,
        terminal=out.terminated[rows],
        env_move=move,
        **fields,
    )
