"""Independent oracles for the exact evaluator (they share no code with deepqsq.exact).

:func:`trap_task_lower_bound` solves :data:`envs.grid.lake.TRAP_TASK` without any
automaton: a product built by hand (goals seen x trap status), the states where the
task is done and safety can be kept forever found by a greatest fixpoint, then value
iteration from below, whose every iterate is a sound lower bound.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def trap_task_lower_bound(model, iterations: int = 200_000, tol: float = 1e-15) -> tuple[float, float]:
    """Pmax of ``(F g0) & (F g1) & (F g2) & G(t0 -> G !t1) & G(t1 -> G !t0)`` from below.

    Product states ``(s, mask, status)``: ``mask`` the goals seen (3 bits), ``status``
    0 (no trap seen), 1 (t0 seen: t1 forbidden), 2 (t1 seen: t0 forbidden), 3
    (violated). Labels are read on entering a state, the start's label first.

    Returns:
        ``(lower bound from the initial distribution, last change of an iterate)``.

    """
    n, A = model.n_states, model.n_actions
    lab = model.labels
    goal = np.array([sum(1 << k for k in range(3) if f"g{k}" in lab[s]) for s in range(n)])
    t0 = np.array(["t0" in lab[s] for s in range(n)])
    t1 = np.array(["t1" in lab[s] for s in range(n)])

    def enter(s, mask, status):
        mask = mask | goal[s]
        dead = (status == 3) | (t0[s] & t1[s]) | ((status == 1) & t1[s]) | ((status == 2) & t0[s])
        status = np.where(dead, 3, np.where(t0[s], 1, np.where(t1[s], 2, status)))
        return mask, status

    def code(s, mask, status):
        return (s * 8 + mask) * 4 + status

    N = n * 32
    xs = np.arange(N)
    s_x, rest = np.divmod(xs, 32)
    mask_x, status_x = np.divmod(rest, 4)
    # One row per (product state, action); unavailable actions copy action 0's row... none here:
    # every grid action is available everywhere.
    rows, cols, vals = [], [], []
    for a in range(A):
        sel = model.act == a
        src, dst, prob = model.src[sel], model.dst[sel], model.prob[sel]
        # For every product state x with env state s = src[t]: successor (dst, enter(...)).
        order = np.argsort(src, kind="stable")
        src, dst, prob = src[order], dst[order], prob[order]
        ptr = np.searchsorted(src, np.arange(n + 1))
        cnt = np.diff(ptr)[s_x]
        x_rep = np.repeat(xs, cnt)
        t_idx = np.concatenate([np.arange(ptr[s], ptr[s + 1]) for s in s_x]) if N else np.zeros(0, int)
        m2, st2 = enter(dst[t_idx], mask_x[x_rep], status_x[x_rep])
        rows.append(x_rep * A + a)
        cols.append(code(dst[t_idx], m2, st2))
        vals.append(prob[t_idx])
    M = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N * A, N))
    # Done and safe forever: mask 7, not violated, and some action keeps that forever.
    good = (mask_x == 7) & (status_x != 3)
    while True:
        stay = (M @ good.astype(float)).reshape(N, A) >= 1 - 1e-12
        keep = good & stay.any(axis=1)
        if (keep == good).all():
            break
        good = keep
    v = good.astype(float)
    delta = np.inf
    for _ in range(iterations):
        new = np.where(good, 1.0, (M @ v).reshape(N, A).max(axis=1))
        delta = float(np.abs(new - v).max())
        v = new
        if delta <= tol:
            break
    s0 = model.start_states
    m0, st0 = enter(s0, np.zeros(len(s0), dtype=int), np.zeros(len(s0), dtype=int))
    return float(model.initial[s0] @ v[code(s0, m0, st0)]), delta
