"""Tabular Q-learning over product states (Eq. 24), per run.

The table is indexed by the product state ``x = (s, e)``: the environment state and
the E-LDGBA state, which holds the LDGBA state ``q`` *and* the frontier ``T`` (the
frontier is part of the key: without it the problem is not Markov once ``f >= 2``).
The update is Eq. 24 with the product's state-dependent discount::

    Q(x, u) <- (1 - alpha) Q(x, u) + alpha [R' + gamma(x) max_{u' ∈ U(x')} Q(x', u')]

with ``alpha = 1 / Count(x, u)`` (Algorithm 1), ``Count(x, u)^-omega`` (a polynomial
rate, ``1/2 < omega <= 1``) or a constant, no bootstrap after a
terminating step, and the max over the actions available in ``x'``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

COUNT, CONSTANT, POWER = 0, 1, 2
LEARNING_RATES = {"count": COUNT, "constant": CONSTANT, "power": POWER}


class QTable(NamedTuple):
    """Per-run tables.

    Attributes:
        q: float64 ``(R, S, E, U)``: ``Q(x, u)``, ``U = A + n_eps``.
        count: int64 ``(R, S, E, U)``: ``Count(x, u)``.
        lr_mode: ``COUNT`` (``alpha = 1/Count``), ``POWER`` (``Count^-alpha``) or ``CONSTANT``.
        alpha: The constant learning rate, or the exponent ``omega`` of ``POWER``.

    """

    q: np.ndarray
    count: np.ndarray
    lr_mode: int
    alpha: float


def new_table(
    runs: int,
    n_states: int,
    n_eldgba: int,
    n_actions: int,
    lr_mode: int,
    alpha: float,
    q_init: float = 0.0,
    known_zero: np.ndarray | None = None,
) -> QTable:
    """Tables with every ``Q`` at ``q_init`` and every count zero (Algorithm 1 lines 6-9: ``q_init = 0``).

    Args:
        known_zero: bool ``(n_eldgba,)``: automaton states whose value is 0 whatever the
            policy (a rejecting sink: no accepting transition is reachable; a state where
            the task is done and the episode ends); they start at 0, not ``q_init``, so
            optimism never draws a run into a violation.

    """
    shape = (runs, n_states, n_eldgba, n_actions)
    q = np.full(shape, float(q_init))
    if known_zero is not None:
        q[:, :, np.asarray(known_zero, dtype=bool), :] = 0.0
    return QTable(q, np.zeros(shape, dtype=np.int64), lr_mode, float(alpha))


@njit(cache=True, inline="always")
def rate(n: int, lr_mode: int, alpha: float) -> float:
    """The learning rate of the ``n``-th update of a pair (Eq. 24's ``alpha``)."""
    if lr_mode == COUNT:
        return 1.0 / n
    if lr_mode == POWER:
        return n**-alpha
    return alpha


@njit(cache=True, inline="always")
def bootstrap(q: np.ndarray, r: int, s1: int, e1: int, mask1: np.ndarray) -> float:
    """``max_{u' in U(x')} q(x', u')`` (0 when ``U(x')`` is empty)."""
    best = -np.inf
    for k in range(mask1.shape[0]):
        if mask1[k] and q[r, s1, e1, k] > best:
            best = q[r, s1, e1, k]
    return best if best > -np.inf else 0.0


@njit(cache=True, inline="always")
def q_update(
    q: np.ndarray,
    count: np.ndarray,
    lr_mode: int,
    alpha: float,
    r: int,
    s: int,
    e: int,
    a: int,
    reward: float,
    discount: float,
    s1: int,
    e1: int,
    terminal: bool,
    mask1: np.ndarray,
) -> None:
    """Eq. 24 for run ``r`` after ``(s, e) --a--> (s1, e1)``.

    Args:
        q, count: ``QTable.q`` and ``QTable.count`` (passed as arrays: numba keeps the
            inlined code fast that way).
        lr_mode, alpha: ``QTable.lr_mode`` and ``QTable.alpha``.
        r, s, e, a: Run, product state and action.
        reward, discount: ``R'`` and ``gamma(x)`` of the step.
        s1, e1: The product state entered.
        terminal: No bootstrap (the episode ended in a sink).
        mask1: bool ``(U,)``: ``U(x')``, the actions available in ``x'``.

    """
    count[r, s, e, a] += 1
    lr = rate(count[r, s, e, a], lr_mode, alpha)
    target = reward
    if not terminal:
        target += discount * bootstrap(q, r, s1, e1, mask1)
    q[r, s, e, a] = (1.0 - lr) * q[r, s, e, a] + lr * target
