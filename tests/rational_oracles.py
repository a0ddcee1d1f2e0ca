"""Exact rational oracles for the exact evaluator (they share no code with deepqsq.exact).

Everything here works in :class:`fractions.Fraction` on the float64 arrays of an
:class:`~deepqsq.exact.product.ExactProduct`, each float converted exactly
(``Fraction(float)``); the only outside help is scipy's strongly connected components
(a graph question, no arithmetic).

* :func:`policy_chain`: a policy's Markov chain (rows divided by their sums: the model
  the evaluator's guarantees are stated for; on the dyadic models of the tests the rows
  already sum to 1 exactly and nothing changes).
* :func:`reach`: absorption probabilities, exactly (graph analysis, then a
  fraction-free Gaussian elimination over the transient states).
* :func:`horizon_truth`: the three numbers of ``horizon_metrics``.
* :func:`satisfaction_truth`, :func:`pmax_truth`: Büchi satisfaction of a policy
  (accepting bottom SCCs) and the maximal one (accepting maximal end components, then
  maximal reachability by policy iteration with strict improvement, whose end is an
  exact proof of optimality: the last policy's value is a pre-fixed point of the
  Bellman operator, so it is above Pmax, the least fixed point, and it is a policy's
  value, so it is below).
* :func:`stiff_mdp`: random MDPs whose probabilities span 12 orders of magnitude and
  are dyadic with few bits, so that the evaluator's own float64 operations on them
  (row sums, policy weights times probabilities) are exact, and :func:`dyadic_policy`.
"""

from __future__ import annotations

from fractions import Fraction
from math import lcm

import numpy as np

from deepqsq.models.mdp import ExplicitMDP

ONE = Fraction(1)
ZERO = Fraction(0)

# ----------------------------------------------------------------------- models
BITS = 40
"""Probabilities are multiples of 2**-BITS (tiny ones down to 2**-40 ~ 9.1e-13)."""

WEIGHT_BITS = 12
"""Policy weights are multiples of 2**-WEIGHT_BITS: a weight times a probability has at
most 12 + 41 significant bits, and sums of such products are multiples of 2**-52 not
above 1, so float64 holds every one of them exactly."""


def _split(rng: np.random.Generator, k: int) -> list[int]:
    """``k`` positive integers summing to 2**BITS: one tiny among three, one tiny or
    a multiple of 2**-8 among two.
    """
    total = 1 << BITS
    if k == 1:
        return [total]
    tiny = 1 << (BITS - int(rng.choice([20, 30, 33, 40])))
    mid = int(rng.integers(1, 255)) << (BITS - 8)
    if k == 2:
        return [tiny, total - tiny] if rng.random() < 0.5 else [mid, total - mid]
    return [tiny, mid, total - tiny - mid]


def stiff_mdp(
    rng: np.random.Generator,
    n: int,
    n_actions: int = 2,
    aps: tuple[str, ...] = ("a", "b", "c"),
    label_p: tuple[float, ...] = (0.4, 0.4, 0.2),
    near_loop: float = 0.25,
) -> ExplicitMDP:
    """A random MDP with dyadic probabilities (multiples of 2**-40) from 2**-40 to
    1 - 2**-40: each action has 1-3 successors, one of them tiny; with probability
    ``near_loop`` an action instead stays put with probability 1 - 2**-e (e in 30, 40),
    a near end component. The initial distribution is dyadic over up to three states.
    """
    rows = []
    for s in range(n):
        for a in range(n_actions):
            if rng.random() < near_loop:
                other = int(rng.choice([x for x in range(n) if x != s]))
                leak = 1.0 / (1 << int(rng.choice([30, 40])))
                rows += [(s, a, s, 1.0 - leak), (s, a, other, leak)]
                continue
            k = min(int(rng.integers(1, 4)), n)
            dst = rng.choice(n, size=k, replace=False)
            for d, q in zip(dst, _split(rng, k)):
                rows.append((s, a, int(d), q / (1 << BITS)))
    labels = [[ap for ap, lp in zip(aps, label_p) if rng.random() < lp] for _ in range(n)]
    starts = rng.choice(n, size=min(3, n), replace=False)
    cuts = np.sort(rng.choice(np.arange(1, 16), size=len(starts) - 1, replace=False))
    shares = np.diff(np.r_[0, cuts, 16]) / 16.0
    initial = np.zeros(n)
    initial[starts] = shares
    return ExplicitMDP.from_transitions([f"a{i}" for i in range(n_actions)], rows, labels, initial, n_states=n)


def decimal_mdp(rng: np.random.Generator, n: int, n_actions: int = 2, aps=("a", "b", "c")) -> ExplicitMDP:
    """Stiff probabilities written as decimals (1e-9 beside 1 - 1e-9, 1e-12, 0.3): their
    float64 rows need not sum to 1 exactly (the guarantee is for rows divided by their sums).
    """
    rows = []
    for s in range(n):
        for a in range(n_actions):
            k = min(int(rng.integers(1, 4)), n)
            dst = rng.choice(n, size=k, replace=False)
            tiny = float(rng.choice([1e-9, 1e-12, 3e-7]))
            probs = {1: [1.0], 2: [tiny, 1.0 - tiny], 3: [tiny, 0.3, 0.7 - tiny]}[k]
            rows += [(s, a, int(d), q) for d, q in zip(dst, probs)]
    labels = [[ap for ap, lp in zip(aps, (0.4, 0.4, 0.2)) if rng.random() < lp] for _ in range(n)]
    return ExplicitMDP.from_transitions([f"a{i}" for i in range(n_actions)], rows, labels, 0, n_states=n)


def ladder_mdp(levels: int, leak_bits: int = 40, jump: float = 0.125) -> ExplicitMDP:
    """A drifting ladder (a near end component that interval iteration cannot close in
    200 sweeps): from level ``s`` the action ``climb`` goes up w.p. 1/16, down w.p. 7/8
    and stays otherwise; level 0 leaks into the ``c`` hole w.p. 2**-leak_bits instead of
    going down; above the top level is the ``a`` goal. ``jump`` reaches the goal w.p.
    ``jump`` and the hole otherwise. Goal and hole are absorbing; start at level 0.
    """
    goal, hole = levels, levels + 1
    leak = 1.0 / (1 << leak_bits)
    rows = []
    for s in range(levels):
        up = s + 1 if s + 1 < levels else goal
        moves = [(up, 1 / 16), (s - 1, 7 / 8)] if s else [(up, 1 / 16), (hole, leak)]
        moves.append((s, 1.0 - sum(q for _, q in moves)))
        rows += [(s, 0, d, q) for d, q in moves]
        rows += [(s, 1, goal, jump), (s, 1, hole, 1.0 - jump)]
    rows += [(goal, 0, goal, 1.0), (hole, 0, hole, 1.0)]
    labels = [[] for _ in range(levels)] + [["a"], ["c"]]
    return ExplicitMDP.from_transitions(["climb", "jump"], rows, labels, 0, n_states=levels + 2)


def slow_gamble(win: int, lose: int, bits: int = 40) -> ExplicitMDP:
    """State 0: ``slow`` reaches the ``a`` goal w.p. win * 2**-bits and the ``c`` hole
    w.p. lose * 2**-bits and stays otherwise (Pmax win / (win + lose) if above 1/4);
    ``risky`` reaches the goal w.p. 1/4 and the hole otherwise.
    """
    t = 1.0 / (1 << bits)
    rows = [(0, 0, 1, win * t), (0, 0, 2, lose * t), (0, 0, 0, 1.0 - (win + lose) * t)]
    rows += [(0, 1, 1, 0.25), (0, 1, 2, 0.75), (1, 0, 1, 1.0), (2, 0, 2, 1.0)]
    return ExplicitMDP.from_transitions(["slow", "risky"], rows, [[], ["a"], ["c"]], 0)


def dyadic_policy(rng: np.random.Generator, p, tiny: bool = True) -> np.ndarray:
    """A random stochastic product policy with weights that are multiples of
    2**-WEIGHT_BITS (some as small as 2**-12), zero off the available actions.
    """
    mask = p.action_mask()
    out = np.zeros(mask.shape)
    unit = 1 << WEIGHT_BITS
    for x in range(p.n_states):
        avail = np.flatnonzero(mask[x])
        if not len(avail):
            continue
        if tiny and len(avail) > 1 and rng.random() < 0.3:
            w = np.zeros(len(avail), dtype=np.int64)
            w[rng.integers(len(avail))] = 1
        else:
            w = rng.integers(0, 8, size=len(avail)) << int(rng.integers(0, 6))
        if w.sum() == 0:
            w[rng.integers(len(avail))] = 1
        # Put the rest of the unit on one action: weights sum to exactly 1.
        main = int(rng.integers(len(avail)))
        w = np.minimum(w, unit // len(avail))
        w[main] += unit - w.sum()
        out[x, avail] = w / unit
    return out


# ------------------------------------------------------------------- the product
def exact_choices(p) -> list[list[tuple[int, Fraction, bool, bool]]]:
    """Per choice, its transitions ``(dst, probability, accepting, round)`` with the
    probabilities converted exactly and divided by the row's exact sum.
    """
    out = []
    for c in range(p.n_choices):
        a, b = int(p.tr_ptr[c]), int(p.tr_ptr[c + 1])
        probs = [Fraction(float(q)) for q in p.tr_prob[a:b]]
        total = sum(probs, ZERO)
        out.append(
            [(int(p.tr_dst[t]), q / total, bool(p.tr_acc[t]), bool(p.tr_round[t])) for t, q in zip(range(a, b), probs)]
        )
    return out


def rows_sum_to_one(p) -> bool:
    """Every choice's float64 probabilities sum to exactly 1 (as rationals)."""
    return all(
        sum((Fraction(float(q)) for q in p.tr_prob[p.tr_ptr[c] : p.tr_ptr[c + 1]]), ZERO) == 1
        for c in range(p.n_choices)
    )


def choice_weights_exact(p, policy: np.ndarray) -> list[Fraction]:
    """Per choice, the exact probability the policy gives it: a stochastic policy
    ``(n, A + n_eps)`` (float weights converted exactly, divided by the state's sum) or
    a deterministic one ``(n,)`` of product actions; the collapsed sink's loop gets 1.
    """
    policy = np.asarray(policy)
    weights = []
    for x in range(p.n_states):
        cs = range(int(p.choice_ptr[x]), int(p.choice_ptr[x + 1]))
        acts = [int(p.choice_action[c]) for c in cs]
        if acts == [-1]:
            w = [ONE]
        elif policy.ndim == 1:
            w = [ONE if a == int(policy[x]) else ZERO for a in acts]
            assert sum(w) == 1, f"state {x}: action {policy[x]} not available"
        else:
            w = [Fraction(float(policy[x, a])) for a in acts]
            total = sum(w, ZERO)
            w = [v / total for v in w]
        weights += w
    return weights


def policy_chain(p, policy: np.ndarray, rows=None):
    """The policy's chain: per state a dict ``dst -> probability`` and the lists of
    ``(src, dst, probability)`` of accepting and of round-completing transitions.
    """
    rows = exact_choices(p) if rows is None else rows
    weights = choice_weights_exact(p, policy)
    cs = np.repeat(np.arange(p.n_states), np.diff(p.choice_ptr))
    P = [{} for _ in range(p.n_states)]
    acc, rnd = [], []
    for c, w in enumerate(weights):
        if w == 0:
            continue
        x = int(cs[c])
        for y, q, is_acc, is_round in rows[c]:
            P[x][y] = P[x].get(y, ZERO) + w * q
            if is_acc:
                acc.append((x, y, w * q))
            if is_round:
                rnd.append((x, y, w * q))
    return P, acc, rnd


# --------------------------------------------------------------------- graphs
def _scc(n: int, edges) -> np.ndarray:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    src = np.array([e[0] for e in edges], dtype=np.int64)
    dst = np.array([e[1] for e in edges], dtype=np.int64)
    graph = sp.csr_matrix((np.ones(len(src)), (src, dst)), shape=(n, n))
    return connected_components(graph, directed=True, connection="strong")[1]


def can_reach(P: list[dict], target: set[int]) -> set[int]:
    """States with a path of positive probability to ``target`` (target included)."""
    pred = [[] for _ in P]
    for x, row in enumerate(P):
        for y, q in row.items():
            if q > 0:
                pred[y].append(x)
    seen = set(target)
    todo = list(target)
    while todo:
        y = todo.pop()
        for x in pred[y]:
            if x not in seen and x not in target:
                seen.add(x)
                todo.append(x)
    return seen


# ---------------------------------------------------------------- linear algebra
def solve(A: list[list[Fraction]], b: list[Fraction]) -> list[Fraction]:
    """``A x = b`` exactly: rows scaled to integers, fraction-free (Bareiss) elimination
    with row pivoting, rational back substitution.

    Raises:
        ZeroDivisionError: If ``A`` is singular.

    """
    n = len(A)
    M = []
    for row, rhs in zip(A, b):
        full = list(row) + [rhs]
        scale = lcm(*(v.denominator for v in full))
        M.append([int(v * scale) for v in full])
    prev = 1
    for k in range(n):
        piv = next((i for i in range(k, n) if M[i][k] != 0), None)
        if piv is None:
            raise ZeroDivisionError("singular system")
        M[k], M[piv] = M[piv], M[k]
        akk = M[k][k]
        rk = M[k]
        for i in range(k + 1, n):
            ri = M[i]
            aik = ri[k]
            for j in range(k + 1, n + 1):
                ri[j] = (ri[j] * akk - aik * rk[j]) // prev
            ri[k] = 0
        prev = akk
    x = [ZERO] * n
    for i in range(n - 1, -1, -1):
        s = Fraction(M[i][n]) - sum((M[i][j] * x[j] for j in range(i + 1, n)), ZERO)
        x[i] = s / M[i][i]
    return x


def reach(P: list[dict], target: set[int]) -> list[Fraction]:
    """Exact probability of reaching ``target`` (absorbing) from every state of the
    chain ``P`` (rows: dicts ``dst -> probability`` summing to 1).
    """
    n = len(P)
    Pt = [({} if x in target else row) for x, row in enumerate(P)]
    live = sorted(can_reach(Pt, target) - set(target))
    index = {x: i for i, x in enumerate(live)}
    A = [[ZERO] * len(live) for _ in live]
    b = [ZERO] * len(live)
    for x, i in index.items():
        A[i][i] += 1
        for y, q in P[x].items():
            if y in target:
                b[i] += q
            elif y in index:
                A[i][index[y]] -= q
    x = solve(A, b) if live else []
    out = [ZERO] * n
    for s in target:
        out[s] = ONE
    for s, i in index.items():
        out[s] = x[i]
    return out


# ------------------------------------------------------------------- the metrics
def per_start(p, values: list[Fraction]) -> tuple[list[Fraction | None], Fraction]:
    """Per environment state the value of its start pair (None if not built), and the
    average under the model's initial distribution (converted exactly, and divided by
    its sum over the start states built, as the evaluator does).
    """
    per = [values[int(x)] if x >= 0 else None for x in p.start]
    init = [Fraction(float(w)) for w in p.model.initial]
    pairs = [(w, v) for w, v in zip(init, per) if w and v is not None]
    mass = sum((w for w, _ in pairs), ZERO)
    return per, (sum((w * v for w, v in pairs), ZERO) / mass) if mass else ZERO


def horizon_truth(p, policy: np.ndarray, horizon: int) -> dict:
    """The exact ``p_safe``, ``expected_rounds`` and ``p_round_before_violation`` per
    product state (``H`` exact backward steps; the last one by exact reachability of
    an extra absorbing "round done" state entered by every round-completing
    transition). Also the finite-horizon pair from the initial distribution computed
    forwards (distributions pushed ``H`` steps), as a check of the backward pass.
    """
    P, _, rnd = policy_chain(p, policy)
    n = p.n_states
    viol = [bool(v) for v in p.violation]
    r = [ZERO] * n
    for x, _, q in rnd:
        r[x] += q
    safe = [ZERO if viol[x] else ONE for x in range(n)]
    rounds = [ZERO] * n
    for _ in range(horizon):
        safe = [ZERO if viol[x] else sum((q * safe[y] for y, q in P[x].items()), ZERO) for x in range(n)]
        rounds = [r[x] + sum((q * rounds[y] for y, q in P[x].items()), ZERO) for x in range(n)]
    # Forwards from the initial distribution.
    mu = [ZERO] * n
    for s, w in enumerate(p.model.initial):
        if w and p.start[s] >= 0:
            mu[int(p.start[s])] += Fraction(float(w))
    fwd_rounds = ZERO
    alive = [ZERO if viol[x] else v for x, v in enumerate(mu)]
    for _ in range(horizon):
        fwd_rounds += sum((m * r[x] for x, m in enumerate(mu) if m), ZERO)
        nxt = [ZERO] * n
        for x, m in enumerate(mu):
            if m:
                for y, q in P[x].items():
                    nxt[y] += m * q
        mu = nxt
        # No violation within H steps: never in the sink at steps 0..H.
        nxt_alive = [ZERO] * n
        for x, m in enumerate(alive):
            if m:
                for y, q in P[x].items():
                    if not viol[y]:
                        nxt_alive[y] += m * q
        alive = nxt_alive
    # One round before violation: round-completing transitions enter "done" (state n).
    done = n
    M = [{} for _ in range(n + 1)]
    M[done] = {done: ONE}
    rounds_of = {}
    for x, y, q in rnd:
        rounds_of[(x, y)] = rounds_of.get((x, y), ZERO) + q
    for x in range(n):
        for y, q in P[x].items():
            q_round = rounds_of.get((x, y), ZERO)
            if q - q_round:
                M[x][y] = M[x].get(y, ZERO) + (q - q_round)
            if q_round:
                M[x][done] = M[x].get(done, ZERO) + q_round
    first = reach(M, {done})[:n]
    return {
        "p_safe": safe,
        "expected_rounds": rounds,
        "p_round_before_violation": first,
        "forward_p_safe": sum(alive, ZERO),
        "forward_rounds": fwd_rounds,
    }


def accepting_bottom(P: list[dict], acc) -> set[int]:
    """States of bottom SCCs of the chain that hold an accepting transition."""
    n = len(P)
    edges = [(x, y) for x, row in enumerate(P) for y, q in row.items() if q > 0]
    label = _scc(n, edges)
    leaves = {label[x] for x, y in edges if label[x] != label[y]}
    good = {label[x] for x, y, q in acc if q > 0 and label[x] == label[y] and label[x] not in leaves}
    return {x for x in range(n) if label[x] in good}


def satisfaction_truth(p, policy: np.ndarray, rows=None) -> list[Fraction]:
    """Exact probability per product state that ``policy`` satisfies the task."""
    P, acc, _ = policy_chain(p, policy, rows)
    return reach(P, accepting_bottom(P, acc))


def accepting_mec_states(p, rows) -> set[int]:
    """States of the product's accepting maximal end components (repeated SCC
    decomposition, choices that leave their SCC removed; accepting: a kept choice has
    an accepting transition).
    """
    n = p.n_states
    cs = np.repeat(np.arange(n), np.diff(p.choice_ptr))
    active = set(range(p.n_choices))
    while True:
        alive = {int(cs[c]) for c in active}
        edges = [(int(cs[c]), y) for c in active for y, q, _, _ in rows[c] if q > 0]
        label = _scc(n, edges)
        keep = {c for c in active if all(y in alive and label[y] == label[cs[c]] for y, _, _, _ in rows[c])}
        if keep == active:
            break
        active = keep
    good = {label[cs[c]] for c in active if any(a for _, _, a, _ in rows[c])}
    return {int(cs[c]) for c in active if label[cs[c]] in good}


def max_reach_truth(p, rows, target: set[int]) -> tuple[list[Fraction], list[int]]:
    """Exact maximal reachability of ``target`` and an optimal choice per state.

    Policy iteration: evaluate the policy exactly, switch a state to a choice that is
    strictly better; the values rise strictly, so it ends, and at the end ``B(v) <= v``
    holds exactly: ``v`` is a pre-fixed point (above Pmax) and a policy's value (below).
    """
    n = p.n_states
    ptr = p.choice_ptr
    sigma = [int(ptr[x]) for x in range(n)]
    for _ in range(1000):
        P = [{} for _ in range(n)]
        for x in range(n):
            for y, q, _, _ in rows[sigma[x]]:
                P[x][y] = P[x].get(y, ZERO) + q
        v = reach(P, target)
        changed = False
        for x in range(n):
            if x in target:
                continue
            best, pick = v[x], None
            for c in range(int(ptr[x]), int(ptr[x + 1])):
                q = sum((q * v[y] for y, q, _, _ in rows[c]), ZERO)
                if q > best:
                    best, pick = q, c
            if pick is not None:
                sigma[x] = pick
                changed = True
        if not changed:
            return v, sigma
    raise AssertionError("policy iteration did not end")


def pmax_truth(p, rows=None) -> list[Fraction]:
    """Exact Pmax of the task per product state."""
    rows = exact_choices(p) if rows is None else rows
    return max_reach_truth(p, rows, accepting_mec_states(p, rows))[0]
