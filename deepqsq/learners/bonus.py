"""Exploration bonus (config section ``bonus``): an intrinsic value beside ``Q``.

The count bonus follows MBIE-EB (Strehl and Littman, 2008): the pair just updated earns
the intrinsic reward::

    r_int = scale / sqrt(N)

where ``N`` counts that pair's updates (``bonus.key: product``: ``Count(x, u)`` of
Eq. 24, counterfactual updates included) or the environment pair's moves
(``bonus.key: env``: ``N(s, a)`` of Eq. 18, shared by every automaton state; ε-moves
earn nothing). Instead of adding ``r_int`` to the task reward, whose discount is near 1
(``gamma_F``) so that a sum of bonuses would swamp the task's values for a very long
time, the learner keeps a second table learned by Eq. 24's rule with its own discount::

    Q_int(x, u) <- (1 - alpha) Q_int(x, u) + alpha [r_int + gamma_int max_{u'} Q_int(x', u')]

and the selector ranks ``Q + beta Q_s + Q_int`` (Eq. 25 plus the bonus). ``Q_int``
starts at ``scale / (1 - gamma_int)``, the value of earning the largest bonus forever,
so that untried pairs, and pairs leading to them, rank above tried ones (with a zero
start the bonus would pull back to what was tried); it falls towards zero as the counts
grow (``r_int`` falls as ``1/sqrt(N)``). ``Q``, the policies evaluated and every metric
are the task's own.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from deepqsq.learners.tabular import bootstrap, rate

NONE, COUNT = 0, 1
BONUS_KINDS = {"none": NONE, "count": COUNT}


class BonusParams(NamedTuple):
    """The tabular learner's exploration settings, as numba reads them.

    Attributes:
        kind: ``NONE`` or ``COUNT``.
        scale: ``r_int`` of a pair updated once.
        gamma: ``gamma_int``.
        env_key: Count environment pairs ``(s, a)`` instead of product pairs.
        counterfactual: Counterfactual updates over automaton states (``agent.counterfactual``).

    """

    kind: int
    scale: float
    gamma: float
    env_key: bool
    counterfactual: bool


def bonus_params(config) -> BonusParams:
    """The :class:`BonusParams` of a validated :class:`~deepqsq.config.schema.Config`."""
    b = config.bonus
    return BonusParams(
        kind=BONUS_KINDS[b.kind],
        scale=float(b.scale),
        gamma=float(b.gamma),
        env_key=b.key == "env",
        counterfactual=bool(config.agent.counterfactual),
    )


def new_intrinsic(runs: int, n_states: int, n_eldgba: int, n_actions: int, params: BonusParams) -> np.ndarray:
    """``Q_int`` at its optimistic start ``scale / (1 - gamma_int)``; a ``(runs, 1, 1, 1)``
    placeholder when there is no bonus.
    """
    if params.kind == NONE:
        return np.zeros((runs, 1, 1, 1))
    return np.full((runs, n_states, n_eldgba, n_actions), params.scale / (1.0 - params.gamma))


@njit(cache=True, inline="always")
def count_bonus(scale: float, n: int) -> float:
    """``r_int = scale / sqrt(n)`` (0 for a pair never counted)."""
    return scale / np.sqrt(n) if n > 0 else 0.0


@njit(cache=True, inline="always")
def intrinsic_update(
    qi: np.ndarray,
    lr: float,
    r: int,
    s: int,
    e: int,
    a: int,
    r_int: float,
    gamma: float,
    s1: int,
    e1: int,
    terminal: bool,
    mask1: np.ndarray,
) -> None:
    """The ``Q_int`` update above for run ``r`` after ``(s, e) --a--> (s1, e1)``, at the
    learning rate ``lr`` of the ``Q`` update it goes with.
    """
    target = r_int
    if not terminal:
        target += gamma * bootstrap(qi, r, s1, e1, mask1)
    qi[r, s, e, a] = (1.0 - lr) * qi[r, s, e, a] + lr * target


@njit(cache=True, inline="always")
def bonus_update(
    qi: np.ndarray,
    count: np.ndarray,
    nsa: np.ndarray,
    lr_mode: int,
    alpha: float,
    scale: float,
    gamma: float,
    env_key: bool,
    r: int,
    s: int,
    e: int,
    a: int,
    env_move: bool,
    s1: int,
    e1: int,
    terminal: bool,
    mask1: np.ndarray,
) -> None:
    """The ``Q_int`` update that goes with the ``Q`` update of ``((s, e), a)`` just made
    (its ``Count`` already raised): ``r_int`` from that count, or with ``env_key`` from
    ``N(s, a)`` (already raised; ε-moves, ``env_move`` False, earn nothing), at the same
    learning rate.
    """
    if env_key:
        r_int = count_bonus(scale, nsa[r, s, a]) if env_move else 0.0
    else:
        r_int = count_bonus(scale, count[r, s, e, a])
    intrinsic_update(qi, rate(count[r, s, e, a], lr_mode, alpha), r, s, e, a, r_int, gamma, s1, e1, terminal, mask1)
