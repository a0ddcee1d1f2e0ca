"""Planning on the learned model (``agent.planning_sweeps``): Q from the counts.

The tabular learner already keeps the maximum-likelihood transition model of Eq. 18,
``p~(s' | s, a) = N(s, a, s') / N(s, a)``, for its safety values, and the automaton is
known. Before each episode, :func:`plan` runs ``sweeps`` in-place (Gauss-Seidel) sweeps
of value iteration over the product on that model::

    Q((s, e), a) <- sum_s' p~(s' | s, a) [R(e, L(s')) + gamma(e, L(s')) max_u' Q((s', delta(e, L(s'))), u')]
    Q((s, e), eps_k) <- gamma_F max_u' Q((s, e_k), u')

for every environment pair tried at least once (``N(s, a) > 0``) in every live E-LDGBA
state, and every ε-move (Definition 4; Eq. 11-12 for reward and discount; no bootstrap
after a terminating sink). Only successors the run has seen appear, and their labels are
the ones observed on entering them. Pairs never tried keep their value: ``agent.q_init``
above every reachable value makes this R-max (Brafman and Tennenholtz, 2002): optimism
about the unknown flows through the plan to the tried pairs that lead there.

Q-learning (Eq. 24) goes on between plans; planning moves values along the whole
model at once where Q-learning moves them one step per visit, which is what long
distances to sparse goals need.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from deepqsq.jit import over_runs
from deepqsq.learners.tabular import QTable
from deepqsq.product.kernels import ProductTables
from deepqsq.safety.tabular import SafetyArrays


@njit(cache=True, inline="always")
def _best(q: np.ndarray, s: int, e: int, available: np.ndarray, eps_next: np.ndarray) -> float:
    """``max_{u in U((s, e))} q`` (0 when nothing is available)."""
    n_env = available.shape[1]
    best = -np.inf
    for a in range(n_env):
        if available[s, a] and q[s, e, a] > best:
            best = q[s, e, a]
    for k in range(eps_next.shape[1]):
        if eps_next[e, k] >= 0 and q[s, e, n_env + k] > best:
            best = q[s, e, n_env + k]
    return best if best > -np.inf else 0.0


@njit(cache=True)
def sweep_model(
    q: np.ndarray,
    succ: np.ndarray,
    weight: np.ndarray,
    norm: np.ndarray,
    known: np.ndarray,
    T: ProductTables,
    sweeps: int,
) -> None:
    """``sweeps`` in-place sweeps of value iteration over one run's product, into ``q``.

    The model is given as weighted successor slots: ``(s, a)`` moves to ``succ[s, a, k]``
    with probability ``weight[s, a, k] / norm[s, a]`` (counts and ``N(s, a)`` for the
    tabular learner; network probabilities and 1 for the deep one). Pairs with
    ``norm[s, a] == 0`` keep their value; successors ``s'`` with ``known[s'] == False``
    (never entered, so their label is unknown) contribute nothing.

    Args:
        q: float64 ``(S, E, U)``: the values, updated in place.
        succ: int ``(S, A, K)``: successor states (any value where the weight is 0).
        weight: ``(S, A, K)``: slot weights (counts or probabilities).
        norm: ``(S, A)``: their normaliser (0: the pair is not planned).
        known: bool ``(S,)``: the states whose labels are known.
        T: The product tables (automaton, labels, rewards and discounts: Eq. 11-12).
        sweeps: Gauss-Seidel sweeps.

    """
    available, eps_next, sink, letters = T.available, T.eps_next, T.sink, T.letters
    nxt, reward, discount, terminal, gamma_F = T.next, T.reward, T.discount, T.terminal, T.gamma_F
    n_states, n_e = q.shape[0], q.shape[1]
    n_env = available.shape[1]
    for _ in range(sweeps):
        for s in range(n_states):
            for e in range(n_e):
                if sink[e] or terminal[e]:
                    continue
                for a in range(n_env):
                    n = norm[s, a]
                    if n == 0 or not available[s, a]:
                        continue
                    total = 0.0
                    for k in range(succ.shape[2]):
                        c = weight[s, a, k]
                        if c == 0:
                            continue
                        s1 = succ[s, a, k]
                        if not known[s1]:
                            continue
                        letter = letters[s1]
                        e1 = nxt[e, letter]
                        v = reward[e, letter]
                        if not terminal[e1]:
                            v += discount[e, letter] * _best(q, s1, e1, available, eps_next)
                        total += c * v
                    q[s, e, a] = total / n
                for k in range(eps_next.shape[1]):
                    t = eps_next[e, k]
                    if t >= 0:
                        q[s, e, n_env + k] = gamma_F * _best(q, s, t, available, eps_next)


@njit(cache=True, nogil=True)
def _plan_runs(lo: int, hi: int, T: ProductTables, Q: QTable, S: SafetyArrays, sweeps: int) -> None:
    """:func:`plan` for runs ``lo`` to ``hi - 1``."""
    known = np.ones(Q.q.shape[1], dtype=np.bool_)
    for r in range(lo, hi):
        sweep_model(Q.q[r], S.succ[r], S.cnt[r], S.nsa[r], known, T, sweeps)


def plan(T: ProductTables, Q: QTable, S: SafetyArrays, sweeps: int) -> None:
    """``sweeps`` sweeps of value iteration on every run's learned model, into ``Q.q``
    (the runs in parallel threads).
    """
    over_runs(_plan_runs, Q.q.shape[0], T, Q, S, int(sweeps))
