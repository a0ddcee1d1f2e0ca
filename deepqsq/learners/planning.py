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
from numba import njit, prange

from deepqsq.learners.tabular import QTable
from deepqsq.product.kernels import ProductTables
from deepqsq.safety.tabular import SafetyArrays


@njit(cache=True, inline="always")
def _best(q: np.ndarray, r: int, s: int, e: int, available: np.ndarray, eps_next: np.ndarray) -> float:
    """``max_{u in U((s, e))} q`` (0 when nothing is available)."""
    n_env = available.shape[1]
    best = -np.inf
    for a in range(n_env):
        if available[s, a] and q[r, s, e, a] > best:
            best = q[r, s, e, a]
    for k in range(eps_next.shape[1]):
        if eps_next[e, k] >= 0 and q[r, s, e, n_env + k] > best:
            best = q[r, s, e, n_env + k]
    return best if best > -np.inf else 0.0


@njit(cache=True, parallel=True)
def plan(T: ProductTables, Q: QTable, S: SafetyArrays, sweeps: int) -> None:
    """``sweeps`` sweeps of value iteration on every run's learned model, into ``Q.q``."""
    q = Q.q
    succ, cnt, nsa = S.succ, S.cnt, S.nsa
    available, eps_next, sink, letters = T.available, T.eps_next, T.sink, T.letters
    nxt, reward, discount, terminate, gamma_F = T.next, T.reward, T.discount, T.terminate_on_sink, T.gamma_F
    n_runs, n_states, n_e = q.shape[0], q.shape[1], q.shape[2]
    n_env = available.shape[1]
    for r in prange(n_runs):
        for _ in range(sweeps):
            for s in range(n_states):
                for e in range(n_e):
                    if sink[e]:
                        continue
                    for a in range(n_env):
                        n = nsa[r, s, a]
                        if n == 0 or not available[s, a]:
                            continue
                        total = 0.0
                        for k in range(succ.shape[3]):
                            c = cnt[r, s, a, k]
                            if c == 0:
                                continue
                            s1 = succ[r, s, a, k]
                            letter = letters[s1]
                            e1 = nxt[e, letter]
                            v = reward[e, letter]
                            if not (terminate and sink[e1]):
                                v += discount[e, letter] * _best(q, r, s1, e1, available, eps_next)
                            total += c * v
                        q[r, s, e, a] = total / n
                    for k in range(eps_next.shape[1]):
                        t = eps_next[e, k]
                        if t >= 0:
                            q[r, s, e, n_env + k] = gamma_F * _best(q, r, s, t, available, eps_next)
