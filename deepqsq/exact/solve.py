"""Exact solvers on an :class:`~deepqsq.exact.product.ExactProduct`.

* Maximal end components (MECs) by repeated SCC decomposition; an MEC is accepting
  when one of its choices has an accepting transition (the product's acceptance is
  Büchi on accepting transitions, so staying in such an MEC and taking that choice
  infinitely often satisfies the formula).
* Maximal reachability of the accepting MECs: graph precomputation (probability 0
  and 1 states), value iteration, then a policy with attractor tie-breaking solved
  exactly with a sparse linear system and improved until no choice is better.
* Markov chains of fixed policies: bottom SCCs, accepting bottom SCCs, absorption
  probabilities by a sparse linear solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepqsq.exact.product import ExactProduct
from deepqsq.graphs import backward_reachable, strongly_connected

VI_TOLERANCE = 1e-12
"""Value iteration stops when no value changes by more than this."""


@dataclass(frozen=True)
class EndComponents:
    """MEC decomposition.

    Attributes:
        label: int64 ``(n,)``: MEC index of each state, -1 outside every MEC.
        choice_in: bool ``(n_choices,)``: the choice belongs to its state's MEC.
        accepting: bool ``(n_mecs,)``.

    """

    label: np.ndarray
    choice_in: np.ndarray
    accepting: np.ndarray

    @property
    def target(self) -> np.ndarray:
        """bool ``(n,)``: states in accepting MECs."""
        return (self.label >= 0) & self.accepting[np.maximum(self.label, 0)]


def end_components(p: ExactProduct) -> EndComponents:
    """Maximal end components of the product and which of them are accepting."""
    n = p.n_states
    cs = p.choice_state
    tc = p.tr_choice
    active_choice = np.ones(p.n_choices, dtype=bool)
    while True:
        active_state = np.zeros(n, dtype=bool)
        active_state[cs[active_choice]] = True
        # A choice stays only if all its successors are active states ...
        remove = np.zeros(p.n_choices, dtype=bool)
        remove[tc[~active_state[p.tr_dst]]] = True
        remove &= active_choice
        # ... and lie in its own SCC of the graph of the remaining choices.
        t_act = (active_choice & ~remove)[tc]
        _, labels = strongly_connected(n, cs[tc[t_act]], p.tr_dst[t_act])
        leaving = t_act & (labels[cs[tc]] != labels[p.tr_dst])
        remove[tc[leaving]] = True
        if not remove.any():
            break
        active_choice &= ~remove
    active_state = np.zeros(n, dtype=bool)
    active_state[cs[active_choice]] = True
    label = np.where(active_state, labels, -1)
    uniq, label_c = np.unique(label[active_state], return_inverse=True)
    compact = np.full(n, -1, dtype=np.int64)
    compact[active_state] = label_c.ravel()
    acc_choice = np.zeros(p.n_choices, dtype=bool)
    acc_choice[tc[p.tr_acc]] = True
    acc_choice &= active_choice
    accepting = np.zeros(len(uniq), dtype=bool)
    accepting[compact[cs[acc_choice]]] = True
    return EndComponents(label=compact, choice_in=active_choice, accepting=accepting)


def _choice_graph(p: ExactProduct) -> tuple[np.ndarray, np.ndarray]:
    return p.choice_state[p.tr_choice], p.tr_dst


def prob1_max(p: ExactProduct, target: np.ndarray) -> np.ndarray:
    """States from which some policy reaches ``target`` with probability 1.

    Greatest fixpoint over ``U``: keep the states that reach ``target`` using only
    choices that never leave ``U`` (each inner step is one graph search).
    """
    cs, tc = p.choice_state, p.tr_choice
    n = p.n_states
    u = np.ones(n, dtype=bool)
    while True:
        leave = np.zeros(p.n_choices, dtype=bool)
        leave[tc[~u[p.tr_dst]]] = True
        ok_t = (~leave & u[cs])[tc]
        r = backward_reachable(n, cs[tc[ok_t]], p.tr_dst[ok_t], target & u) & u
        if (r == u).all():
            return u
        u = r


def _state_max(p: ExactProduct, q: np.ndarray) -> np.ndarray:
    """Per state, the max of a per-choice vector (-inf for states without choices)."""
    ptr = p.choice_ptr
    has = np.diff(ptr) > 0
    out = np.full(p.n_states, -np.inf)
    out[has] = np.maximum.reduceat(q, ptr[:-1][has])
    return out


def _value_iteration(p: ExactProduct, v: np.ndarray, maybe: np.ndarray, tol: float) -> np.ndarray:
    """Bellman iteration ``v(x) = max_c sum_y P(c, y) v(y)`` on ``maybe`` states,
    from a lower bound ``v``.
    """
    P = p.matrix
    for _ in range(10_000_000):
        new = np.where(maybe, _state_max(p, P @ v), v)
        delta = np.abs(new - v).max() if len(v) else 0.0
        v = new
        if delta <= tol:
            break
    return v


def max_reach(p: ExactProduct, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximal probability to reach ``target`` and a policy attaining it.

    Value iteration from below gives near-optimal values; a policy is extracted from
    them with attractor tie-breaking (no trap outside the target) and improved by
    policy iteration: each round solves the policy's values exactly (sparse linear
    system) and switches only where a choice is strictly better, which can never
    create a trap. At the end no choice improves on the policy's values, so they are
    a fixed point of the Bellman operator; being achievable, they are at most Pmax,
    and Pmax is the least such fixed point: they are Pmax.

    Returns:
        ``(values, policy)``: float64 ``(n,)`` and, per state, the choice index of an
        optimal memoryless policy outside ``target`` (-1 inside ``target``).

    """
    n = p.n_states
    src, dst = _choice_graph(p)
    can = backward_reachable(n, src, dst, target)
    one = prob1_max(p, target)
    maybe = can & ~one
    v = np.where(one, 1.0, 0.0)
    if maybe.any():
        v = _value_iteration(p, v, maybe, VI_TOLERANCE)
    policy = _extract_policy(p, v, target, one, maybe)
    cs = p.choice_state
    for _ in range(1000):
        v_pol = reach_under_policy(p, policy, target)
        q = p.matrix @ v_pol
        best = _state_max(p, q)
        improve = maybe & (best > v_pol + 1e-12)
        if not improve.any():
            break
        argmax = np.flatnonzero((q == best[cs]) & improve[cs])
        states = cs[argmax]
        first = np.unique(states, return_index=True)[1]
        policy[states[first]] = argmax[first]
    return v_pol, policy


def _extract_policy(
    p: ExactProduct,
    v: np.ndarray,
    target: np.ndarray,
    one: np.ndarray,
    maybe: np.ndarray,
    tol: float = 1e-9,
) -> np.ndarray:
    """A memoryless policy from values: among near-optimal choices pick one that
    moves towards ``target`` (attractor layers), so that no end component outside
    the target can trap the run. In probability-1 states only choices that stay
    among them count as optimal.
    """
    cs, tc = p.choice_state, p.tr_choice
    q = p.matrix @ v
    near = q >= _state_max(p, q)[cs] - tol
    leave_one = np.zeros(p.n_choices, dtype=bool)
    leave_one[tc[~one[p.tr_dst]]] = True
    near = np.where(one[cs], ~leave_one, near)
    policy = _attractor(p, near, target, (maybe | one) & ~target)
    rest = (policy < 0) & ~target & (np.diff(p.choice_ptr) > 0)
    policy[rest] = p.choice_ptr[:-1][rest]  # value 0: any choice
    return policy


def _attractor(p: ExactProduct, allowed: np.ndarray, goal: np.ndarray, todo: np.ndarray, policy=None) -> np.ndarray:
    """Each state in ``todo`` from which ``goal`` is reachable through ``allowed``
    choices gets an allowed choice towards a state closer to ``goal`` (breadth-first
    distance), so following the choices reaches ``goal`` with positive probability
    from everywhere; -1 where there is none. States in ``goal`` keep ``policy``.
    """
    from scipy.sparse.csgraph import breadth_first_order

    from deepqsq.graphs import _matrix

    cs, tc = p.choice_state, p.tr_choice
    n = p.n_states
    policy = np.full(n, -1, dtype=np.int64) if policy is None else policy.copy()
    ok_t = allowed[tc]
    src, dst = cs[tc[ok_t]], p.tr_dst[ok_t]
    goals = np.flatnonzero(goal)
    if not len(goals):
        return policy
    # Reverse graph with a virtual root pointing at every goal state.
    rsrc = np.concatenate([dst, np.full(len(goals), n)])
    rdst = np.concatenate([src, goals])
    order, pred = breadth_first_order(_matrix(n + 1, rsrc, rdst), n, directed=True, return_predecessors=True)
    pred = pred[:n]
    step = todo & ~goal & (pred >= 0)
    # A transition of an allowed choice of x into pred[x] marks a choice towards goal.
    t = np.flatnonzero(ok_t & step[cs[tc]])
    x = cs[tc[t]]
    t = t[p.tr_dst[t] == pred[x]]
    x = cs[tc[t]]
    first = np.unique(x, return_index=True)[1]
    policy[x[first]] = tc[t[first]]
    return policy


def reach_under_policy(p: ExactProduct, policy: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Probability to reach ``target`` under a memoryless choice policy (exact).

    Args:
        policy: Choice index per state (ignored in ``target``, may be -1 there).

    """
    P, _, _ = chain_matrix(p, np.where(target, -1, policy))
    return absorption(P, target)


def mec_policy(p: ExactProduct, mecs: EndComponents) -> np.ndarray:
    """Inside accepting MECs, a choice per state that stays in the MEC and moves
    towards a choice with an accepting transition (so accepting transitions recur
    with probability 1). -1 elsewhere.
    """
    cs, tc = p.choice_state, p.tr_choice
    in_target = mecs.target
    ok = mecs.choice_in & in_target[cs]
    acc_choice = np.zeros(p.n_choices, dtype=bool)
    acc_choice[tc[p.tr_acc]] = True
    acc_choice &= ok
    policy = np.full(p.n_states, -1, dtype=np.int64)
    idx = np.flatnonzero(acc_choice)
    first = np.unique(cs[idx], return_index=True)[1]
    policy[cs[idx[first]]] = idx[first]
    return _attractor(p, ok, policy >= 0, in_target & (policy < 0), policy)


def chain_matrix(p: ExactProduct, policy: np.ndarray):
    """The Markov chain of a policy.

    Args:
        policy: Either int ``(n,)`` choice indices (-1: the state has no outgoing
            edge in the chain), or float ``(n_choices,)``
            probabilities of each choice (summing to 1 per state).

    Returns:
        ``(P, acc, rnd)``: scipy CSR ``(n, n)`` transition matrix and CSR matrices of
        the probability of an accepting / round-completing transition per edge.

    """
    import scipy.sparse as sp

    n = p.n_states
    policy = np.asarray(policy)
    if policy.dtype.kind in "iu":
        weights = np.zeros(p.n_choices)
        weights[policy[policy >= 0]] = 1.0
    else:
        weights = policy
    w = weights[p.tr_choice] * p.tr_prob
    rows = p.choice_state[p.tr_choice]
    P = sp.csr_matrix((w, (rows, p.tr_dst)), shape=(n, n))
    acc = sp.csr_matrix((w * p.tr_acc, (rows, p.tr_dst)), shape=(n, n))
    rnd = sp.csr_matrix((w * p.tr_round, (rows, p.tr_dst)), shape=(n, n))
    return P, acc, rnd


def accepting_bsccs(P, acc) -> np.ndarray:
    """bool ``(n,)``: states in bottom SCCs of the chain that hold an accepting edge."""
    n = P.shape[0]
    coo = P.tocoo()
    pos = coo.data > 0
    src, dst = coo.row[pos], coo.col[pos]
    count, labels = strongly_connected(n, src, dst)
    leaves = np.zeros(count, dtype=bool)
    leaves[labels[src[labels[src] != labels[dst]]]] = True
    bottom = ~leaves
    a = acc.tocoo()
    apos = a.data > 0
    has_acc = np.zeros(count, dtype=bool)
    inner = labels[a.row[apos]] == labels[a.col[apos]]
    has_acc[labels[a.row[apos][inner]]] = True
    return (bottom & has_acc)[labels]


def absorption(P, target: np.ndarray) -> np.ndarray:
    """Probability of reaching ``target`` in the chain ``P`` (target made absorbing)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = P.shape[0]
    coo = P.tocoo()
    pos = (coo.data > 0) & ~target[coo.row]
    reach = backward_reachable(n, coo.row[pos], coo.col[pos], target)
    idx = np.flatnonzero(reach & ~target)
    v = np.where(target, 1.0, 0.0)
    if len(idx):
        sub = P[idx]
        A = sp.identity(len(idx), format="csr") - sub[:, idx]
        b = np.asarray(sub[:, np.flatnonzero(target)].sum(axis=1)).ravel()
        v[idx] = spla.spsolve(A.tocsc(), b)
    return np.clip(v, 0.0, 1.0)
