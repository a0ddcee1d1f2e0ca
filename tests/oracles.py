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
    combo = np.arange(32)
    mask_c, status_c = np.divmod(combo, 4)
    # Every model transition (s, a, s', p) read in each of the 32 (mask, status) memories.
    src, act, dst, prob = (x[:, None] for x in (model.src, model.act, model.dst, model.prob))
    m2, st2 = enter(np.broadcast_to(dst, (len(model.dst), 32)), mask_c[None, :], status_c[None, :])
    rows = (src * 32 + combo[None, :]) * A + act
    cols = code(dst, m2, st2)
    M = sp.csr_matrix((np.broadcast_to(prob, rows.shape).ravel(), (rows.ravel(), cols.ravel())), shape=(N * A, N))
    xs = np.arange(N)
    mask_x, status_x = np.divmod(xs % 32, 4)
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


def recurrence_lower_bound(
    model, goals=("g0", "g1"), avoid="hole", iterations: int = 200_000, tol: float = 1e-15
) -> tuple[float, float]:
    """Pmax of ``GF goals[0] & GF goals[1] & ... & G !avoid`` from below, without automata.

    A run satisfies it iff it never enters an ``avoid`` state and ends in an end
    component that holds a state of every goal; so Pmax is the maximal probability of
    reaching such an end component of the ``avoid``-free part (maximal end
    components by repeated SCC decomposition, then value iteration from below).

    Returns:
        ``(lower bound from the initial distribution, last change of an iterate)``.

    """
    from scipy.sparse.csgraph import connected_components

    n, A = model.n_states, model.n_actions
    bad = np.array([avoid in lab for lab in model.labels])
    sa = model.src * A + model.act
    M = sp.csr_matrix((model.prob, (sa, model.dst)), shape=(n * A, n))
    exists = np.zeros(n * A, dtype=bool)
    exists[sa] = True
    # Maximal end components of the avoid-free part: drop actions that can leave the
    # states that still have actions, or their SCC, until nothing changes.
    alive = exists & ~np.repeat(bad, A)
    while True:
        has = np.zeros(n, dtype=bool)
        has[np.flatnonzero(alive) // A] = True
        keep = alive & ~((M @ (~has).astype(float)) > 0)
        t = keep[sa]
        graph = sp.csr_matrix((np.ones(int(t.sum())), (model.src[t], model.dst[t])), shape=(n, n))
        _, comp = connected_components(graph, directed=True, connection="strong")
        cross = np.zeros(n * A, dtype=bool)
        cross[sa[t & (comp[model.src] != comp[model.dst])]] = True
        keep &= ~cross
        if (keep == alive).all():
            break
        alive = keep
    in_mec = np.zeros(n, dtype=bool)
    in_mec[np.flatnonzero(alive) // A] = True
    good = np.zeros(n, dtype=bool)
    for c in np.unique(comp[in_mec]):
        members = in_mec & (comp == c)
        if all(any(g in model.labels[s] for s in np.flatnonzero(members)) for g in goals):
            good |= members
    v = good.astype(float)
    delta = np.inf
    avail = exists.reshape(n, A)
    for _ in range(iterations):
        q = np.where(avail, (M @ v).reshape(n, A), 0.0)
        new = np.where(good, 1.0, np.where(bad, 0.0, q.max(axis=1)))
        delta = float(np.abs(new - v).max())
        v = new
        if delta <= tol:
            break
    return float(model.initial @ v), delta
