"""Counterfactual relabelling (``agent.counterfactual``): more transitions per step.

The automaton is known, so one environment move teaches what the same move would
have done in every other automaton state: a move ``s --a--> s'`` observed in
E-LDGBA state ``e`` is stored again for every other live state ``e_c`` with the
automaton's own successor ``delta(e_c, L(s'))``, reward and discount (Eq. 11-12), and
every ε-move the live states offer in the state entered is stored as well (the
environment does not move, nothing is earned, the discount is ``gamma_F``). The
safety networks see each environment move once (``env_move`` is False here).
"""

from __future__ import annotations

import numpy as np

from deepqsq.deep.bound import ReturnBound
from deepqsq.deep.replay import ReplayBuffer
from deepqsq.product.vector import VectorProduct


def _no_move(m: int) -> dict[str, np.ndarray]:
    return {
        "env_move": np.zeros(m, dtype=bool),
        "displacement": np.zeros((m, 2), np.float32),
        "disp_class": np.zeros(m, np.int64),
        "safe_next": np.ones(m, np.float32),
    }


def store_counterfactual(
    buffer: ReplayBuffer,
    product: VectorProduct,
    live_e: np.ndarray,
    features_before: np.ndarray,
    e_before: np.ndarray,
    actions: np.ndarray,
    rows: np.ndarray,
    moved: np.ndarray,
    moves: bool = True,
    bound: ReturnBound | None = None,
) -> None:
    """Add the relabelled transitions of one vector step to ``buffer``.

    Args:
        buffer: The run's replay buffer.
        product: The run's product, *after* the step.
        live_e: int ``(k,)``: the E-LDGBA states that are not sinks.
        features_before: float32 ``(n, d)``: the environment features before the step.
        e_before: int ``(n,)``: the E-LDGBA states before the step.
        actions: int ``(n,)``: the actions taken.
        rows: int ``(m,)``: the rows that were active.
        moved: bool ``(n,)``: the row's environment moved.
        moves: Relabel the environment moves too (False: ``dqn.n_step > 1``, where
            :class:`~deepqsq.deep.nstep.NStepQueue` relabels them as whole segments).
        bound: With ``dqn.return_bound``, the run's :class:`~deepqsq.deep.bound.ReturnBound`:
            the relabelled moves are noted there (after its ``moved`` for this step).

    """
    task, auto, env = product.task, product.auto, product.env
    moved_rows = rows[moved[rows]] if moves else rows[:0]
    if len(moved_rows):
        r = np.repeat(moved_rows, len(live_e))
        e_c = np.tile(live_e, len(moved_rows))
        keep = e_c != e_before[r]
        r, e_c = r[keep], e_c[keep]
        letters = env.letters()[r]
        e1 = auto.next[e_c, letters]
        positions = buffer.add(
            obs=product.observe(e_c, features_before[r]),
            action=actions[r],
            reward=task.reward_table[e_c, letters],
            discount=task.discount_table[e_c, letters],
            next_obs=product.observe(e1, env.features()[r]),
            next_mask=task.action_mask(env.available()[r], e1),
            terminal=task.terminal[e1],
            **_no_move(len(r)),
        )
        if bound is not None:
            bound.note(buffer, positions, r, *bound.tags(r), e_c)
    if auto.n_eps:
        feats, env_avail = env.features(), env.available()
        ee, kk = np.nonzero(auto.eps_next[live_e] >= 0)
        if len(ee) and len(rows):
            r = np.repeat(rows, len(ee))
            e_c = np.tile(live_e[ee], len(rows))
            k = np.tile(kk, len(rows))
            e1 = auto.eps_next[e_c, k]
            buffer.add(
                obs=product.observe(e_c, feats[r]),
                action=product.n_env_actions + k,
                reward=np.zeros(len(r)),
                discount=np.full(len(r), task.gamma_F),
                next_obs=product.observe(e1, feats[r]),
                next_mask=task.action_mask(env_avail[r], e1),
                terminal=np.zeros(len(r), dtype=bool),
                **_no_move(len(r)),
            )
