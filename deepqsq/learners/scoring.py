"""Eq. 25 and the greedy policy: how every learner turns its values into actions.

Eq. 25 scores a product action ``u`` in ``x = (s, e)`` by ``Q(x, u) + beta Q_s(s, u)``;
an ε-action keeps the environment in ``s``, so its safety value is the state's own,
``u_s(s)``. :func:`eq25_row` is the one definition: the tabular training kernel
inlines it, :func:`eq25_scores` applies it to a batch (the deep learner's steps and
every evaluation).

The greedy policy breaks ties the way the agent does (:func:`~deepqsq.explore.selectors.argmax_random`:
uniformly among the actions of exactly maximal score, docs/paper.md R8), so
:func:`greedy_distribution` is the distribution of the agent's own greedy choice.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def eq25_row(q: np.ndarray, qs: np.ndarray, us: float, beta: float, out: np.ndarray) -> None:
    """Eq. 25 for one product state.

    Args:
        q: ``(U,)``: ``Q(x, u)``, the environment's ``A`` actions first, then the ε-actions.
        qs: ``(A,)``: ``Q_s(s, a)``.
        us: ``u_s(s)``, the safety value of staying (ε-actions).
        beta: The weight of the safety values.
        out: ``(U,)`` float64, written.

    """
    n_env = qs.shape[0]
    for a in range(n_env):
        out[a] = q[a] + beta * qs[a]
    for a in range(n_env, q.shape[0]):
        out[a] = q[a] + beta * us


@njit(cache=True)
def _eq25_batch(q: np.ndarray, qs: np.ndarray, us: np.ndarray, beta: float) -> np.ndarray:
    out = np.empty(q.shape, dtype=np.float64)
    for i in range(q.shape[0]):
        eq25_row(q[i], qs[i], us[i], beta, out[i])
    return out


def eq25_scores(q: np.ndarray, qs: np.ndarray, us: np.ndarray, beta: float) -> np.ndarray:
    """Eq. 25 for a batch: float64 ``(n, U)`` from ``q (n, U)``, ``qs (n, A)``, ``us (n,)``."""
    q = np.ascontiguousarray(q, dtype=np.float64)
    qs = np.ascontiguousarray(qs, dtype=np.float64)
    us = np.ascontiguousarray(us, dtype=np.float64)
    if q.ndim != 2 or qs.shape != (q.shape[0], qs.shape[-1]) or us.shape != (q.shape[0],) or qs.shape[1] > q.shape[1]:
        raise ValueError(f"eq25_scores: shapes q {q.shape}, qs {qs.shape}, us {us.shape} do not fit")
    return _eq25_batch(q, qs, us, float(beta))


def greedy_distribution(scores: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """float ``(..., U)``: probability ``1/k`` on each of the ``k`` available actions of
    maximal score (exact ties, as the agent breaks them); rows without an available
    action are all zero.
    """
    masked = np.where(mask, scores, -np.inf)
    best = masked.max(axis=-1, keepdims=True)
    ties = mask & (masked == best)
    k = ties.sum(axis=-1, keepdims=True)
    return np.where(k > 0, ties / np.maximum(k, 1), 0.0)


def greedy_first(scores: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """int ``(...)``: the first available action of maximal score (for plots, which
    draw one action per state; -1 where none is available).
    """
    masked = np.where(mask, scores, -np.inf)
    return np.where(mask.any(axis=-1), masked.argmax(axis=-1), -1)
