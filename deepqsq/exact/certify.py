"""Certified reachability values: double-double policy iteration and Lyapunov certificates.

The undecided states of a reachability problem (neither 0 nor 1 by graph analysis)
are grouped into *nodes*: the maximal end components among them, collapsed, and
single states otherwise (:class:`Quotient`). On the nodes no end component is left,
so every policy leaves them with probability 1 and each policy's values solve a
non-singular linear system. Then:

1. **Values in double-double.** A policy's values come from a float64 sparse LU
   factorisation refined with residuals computed in double-double
   (:mod:`deepqsq.exact.dd`): the residual of the *given* model (rows as stored,
   divided by their sums, moves inside a node dropping out) falls to about 1e-32.
2. **Policy iteration** switches a node to a better exit where the gain exceeds what
   the values' certified error can explain; it ends at a policy no exit improves.
3. **Lower bound.** With ``t`` the policy's expected number of moves to leave the
   nodes (``t = 1 + P t``), ``B_sigma(x - eta t) = x - eta t + eta + residual``, so for
   ``eta`` above the residual ``l = x - eta t`` is a post-fixed point of the policy's
   operator: below the policy's value (its chain is transient), hence below Pmax.
4. **Upper bound.** ``u = x + w`` with a *slack* ``w >= 0`` such that
   ``w(v) >= gain(c) + margin + P_c w`` for every exit ``c`` (:func:`slack`: the value
   of a total-reward problem with reward ``gain + 2 margin`` per move, in float64,
   whose values are tiny); then ``B(u) <= u``, a pre-fixed point of the Bellman
   operator, so an upper bound on the maximal reachability probability
   (Knaster-Tarski: that is the least fixed point of ``B``), whatever the end
   components. On *plateaus* of tied values, where tied choices can drift for 10^16
   moves, ``u`` is constant (:func:`plateaus`): moves inside one drop out of the check.
5. **The check.** Both inequalities are checked per choice in double-double with a
   rigorous rounding bound (``excess + error <= 0``, :func:`deepqsq.exact.dd.excess`):
   the bounds are proofs, not estimates, for the model whose rows are the float64
   probabilities divided by their sums.

On the frozen lakes of the tests the slack stays below 1e-20 and ``eta t`` below
1e-25, so the bounds are as tight as float64 can write them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from deepqsq.exact.dd import dd_add, dd_scaled, excess, round_down, round_up

PLATEAUS = (1e-20, 1e-16, 1e-13, 1e-11)
"""Value tolerances of :func:`plateaus` tried in turn: the larger, the more drifting
ties are merged and the looser the bound (by at most the tolerance times a plateau's
diameter)."""

MAX_MOVES = 1e14
"""A policy of the slack problem whose expected moves exceed this is numerically
meaningless in float64 (its nearly closed classes are merged instead)."""

MERGES = 50
"""Rounds of merging closed classes into plateaus before the upper bound gives up."""

SLACK_MARGIN = 1e-27
"""Margin per move of the upper bound's slack (:func:`slack`), first try: above the
float64 rounding of the slack's own computation (1e-16 of values below 1e-11), and
small, since the slack grows with the margin times the moves that near-ties allow;
raised when the check shows the slack's rounding is larger."""

_REFINE = 12
"""Refinement steps of a policy's values at most (each gains ~16 digits on chains
with moderate absorption times; they stop when the residual stops falling)."""


@dataclass(frozen=True, eq=False)
class Quotient:
    """Undecided states grouped into nodes, for one reachability problem.

    Attributes:
        node_of: int64 ``(n_states,)``: the node of each undecided state, -1 for the
            settled ones.
        n_nodes: Number of nodes.
        base: float64 ``(n_states,)``: the values of settled states (0 or 1); 0 on
            undecided ones.
        exits: int64 ``(k,)``: the choices of undecided states with positive probability
            of leaving their node, sorted by node.
        exit_ptr: int64 ``(n_nodes + 1,)``: node ``v``'s exits are
            ``exits[exit_ptr[v]:exit_ptr[v + 1]]``.
        exit_node: int64 ``(k,)``: the node of each exit.
        P: scipy CSR ``(k, n_nodes)``: the exit's probabilities to other nodes, divided
            by its probability of leaving (for factorisations only: rounded).
        b: float64 ``(k,)``: the exit's conditional expected settled value.
        leaves: bool ``(k,)``: the exit reaches a settled state with positive probability.
        model: ``(choice_state, tr_ptr, tr_dst, tr_prob)`` of the underlying model.

    """

    node_of: np.ndarray
    n_nodes: int
    base: np.ndarray
    exits: np.ndarray
    exit_ptr: np.ndarray
    exit_node: np.ndarray
    P: object
    b: np.ndarray
    leaves: np.ndarray
    model: tuple

    def states_values(self, xh: np.ndarray, xl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node values as per-state double-double arrays (settled states: ``base``)."""
        vh = self.base.copy()
        vl = np.zeros_like(vh)
        inside = self.node_of >= 0
        vh[inside] = xh[self.node_of[inside]]
        vl[inside] = xl[self.node_of[inside]]
        return vh, vl

    def excess(self, choices: np.ndarray, vh: np.ndarray, vl: np.ndarray):
        """:func:`deepqsq.exact.dd.excess` of ``choices`` on this quotient."""
        cs, tr_ptr, tr_dst, tr_prob = self.model
        return excess(choices, cs, self.node_of, tr_ptr, tr_dst, tr_prob, vh, vl)

    def node_array(self, values: np.ndarray) -> np.ndarray:
        """A per-node float64 array as a per-state one (0 on settled states)."""
        out = np.zeros(len(self.node_of))
        inside = self.node_of >= 0
        out[inside] = values[self.node_of[inside]]
        return out


def quotient(
    choice_state: np.ndarray,
    tr_ptr: np.ndarray,
    tr_dst: np.ndarray,
    tr_prob: np.ndarray,
    node_of: np.ndarray,
    base: np.ndarray,
) -> Quotient:
    """Build the :class:`Quotient` of a model for a node assignment.

    Raises:
        ValueError: If a node has no exit (it would be an end component).

    """
    import scipy.sparse as sp

    node_of = np.asarray(node_of, dtype=np.int64)
    n_nodes = int(node_of.max(initial=-1)) + 1
    tr_choice = np.repeat(np.arange(len(tr_ptr) - 1), np.diff(tr_ptr))
    owner = node_of[choice_state[tr_choice]]
    live = owner >= 0
    out = live & ((node_of[tr_dst] != owner) | (node_of[tr_dst] < 0))
    n_choices = len(tr_ptr) - 1
    mass = np.bincount(tr_choice[out], weights=tr_prob[out], minlength=n_choices)
    exits = np.flatnonzero((node_of[choice_state] >= 0) & (mass > 0))
    exit_node = node_of[choice_state[exits]]
    order = np.argsort(exit_node, kind="stable")
    exits, exit_node = exits[order], exit_node[order]
    counts = np.bincount(exit_node, minlength=n_nodes)
    if n_nodes and counts.min() == 0:
        raise ValueError(f"node {int(np.argmin(counts))} has no exit")
    exit_ptr = np.r_[0, np.cumsum(counts)].astype(np.int64)
    row_of = np.full(n_choices, -1, dtype=np.int64)
    row_of[exits] = np.arange(len(exits))
    t = np.flatnonzero(out & (row_of[tr_choice] >= 0))
    rows = row_of[tr_choice[t]]
    w = tr_prob[t] / mass[tr_choice[t]]
    to_node = node_of[tr_dst[t]] >= 0
    P = sp.csr_matrix((w[to_node], (rows[to_node], node_of[tr_dst[t][to_node]])), shape=(len(exits), n_nodes))
    b = np.bincount(rows[~to_node], weights=w[~to_node] * base[tr_dst[t][~to_node]], minlength=len(exits))
    leaves = np.bincount(rows[~to_node], minlength=len(exits)) > 0
    return Quotient(
        node_of=node_of,
        n_nodes=n_nodes,
        base=np.where(node_of >= 0, 0.0, base).astype(np.float64),
        exits=exits.astype(np.int64),
        exit_ptr=exit_ptr,
        exit_node=exit_node.astype(np.int64),
        P=P,
        b=b,
        leaves=leaves,
        model=(choice_state, tr_ptr, tr_dst, tr_prob),
    )


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A policy's values on a quotient, in double-double, and its expected moves.

    Attributes:
        sigma: int64 ``(n_nodes,)``: the policy, an index into ``Quotient.exits`` per node.
        xh, xl: float64 ``(n_nodes,)``: the values, ``xh + xl``.
        estimate: float64 ``(n_nodes,)``: the residual as computed (without the bound
            on its rounding): the values are within about ``estimate * moves`` of the
            policy's true values.
        moves: float64 ``(n_nodes,)``: expected moves until the policy leaves the nodes.
        lu: The factorisation of ``I - P_sigma``.

    """

    sigma: np.ndarray
    xh: np.ndarray
    xl: np.ndarray
    estimate: np.ndarray
    moves: np.ndarray
    lu: object


def evaluate(q: Quotient, sigma: np.ndarray) -> Evaluation | None:
    """The values of ``sigma`` by LU in float64 refined with double-double residuals.

    Returns None if the factorisation fails or gives non-finite values.
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    A = (sp.identity(q.n_nodes, format="csc") - q.P[sigma].tocsc()).tocsc()
    try:
        lu = spla.splu(A)
    except (RuntimeError, ValueError):
        return None
    chosen = q.exits[sigma]

    def residual(xh, xl):
        vh, vl = q.states_values(xh, xl)
        r, err, m = q.excess(chosen, vh, vl)
        return r / m, np.abs(r) / m + err / m

    xh = lu.solve(q.b[sigma])
    xl = np.zeros(q.n_nodes)
    if not np.all(np.isfinite(xh)):
        return None
    step, rel = residual(xh, xl)
    scale = float(np.max(np.abs(xh), initial=0.0))
    for _ in range(_REFINE):
        size = float(np.max(rel, initial=0.0))
        if size <= 1e-31 * scale:
            break
        nh, nl = dd_add(xh, xl, lu.solve(step))
        if not np.all(np.isfinite(nh)):
            break
        n_step, n_rel = residual(nh, nl)
        n_size = float(np.max(n_rel, initial=0.0))
        if n_size >= size:
            break  # no progress: keep the better values
        xh, xl, step, rel = nh, nl, n_step, n_rel
        if n_size > size / 4:
            break
    moves = lu.solve(np.ones(q.n_nodes))
    moves = moves + lu.solve(1.0 - A @ moves)
    if not (np.all(np.isfinite(moves)) and np.all(moves >= 1.0 - 1e-6)):
        return None
    return Evaluation(sigma=sigma, xh=xh, xl=xl, estimate=np.abs(step), moves=np.maximum(moves, 1.0), lu=lu)


def _eta_range(q: Quotient, choices: np.ndarray, vh, vl, t: np.ndarray, sign: float) -> tuple[float, float]:
    """The range ``[low, high]`` of ``eta`` for which ``v + sign * eta * t`` passes the
    check on ``choices`` (``sign = -1``: a post-fixed point; ``+1``: a pre-fixed point),
    from float64 estimates; empty (``low > high``) if there is none.

    Along choice ``c`` the check needs ``eta * fall(c) >= need(c)``, ``fall`` being how
    much ``t`` falls along it (times its mass) and ``need`` the excess to cover.
    """
    r, err, _ = q.excess(choices, vh, vl)
    th = q.node_array(t)
    dt, dt_err, _ = q.excess(choices, th, np.zeros_like(th))
    need = (-r if sign < 0 else r) + err
    low, high = 0.0, np.inf
    falls = dt + dt_err < 0
    if falls.any():
        low = float(np.max(np.maximum(need[falls], 0.0) / -(dt[falls] + dt_err[falls])))
    rises = ~falls
    if rises.any():
        if np.any(need[rises] > 0):
            return np.inf, 0.0
        rise = dt[rises] + dt_err[rises]
        pos = rise > 0
        if pos.any():
            high = float(np.min(-need[rises][pos] / rise[pos]))
    return low, high


@dataclass(frozen=True, eq=False)
class Certified:
    """Certified bounds per node.

    Attributes:
        lower, upper: float64 ``(n_nodes,)``.
        evaluation: The final policy's evaluation.

    """

    lower: np.ndarray
    upper: np.ndarray
    evaluation: Evaluation


def _check(q: Quotient, choices: np.ndarray, h: np.ndarray, low: np.ndarray, sign: float) -> bool:
    """The exact check: every listed choice has ``excess <= 0`` (``sign = +1``, a
    pre-fixed point) or ``>= 0`` (``sign = -1``, a post-fixed point), rounding included.

    Values must lie in ``[0, 1]``. Choices of nodes at exactly 1 (for ``+1``) or 0
    (for ``-1``) pass whatever their successors (``B(u) <= 1``, ``B(l) >= 0``) and are
    not checked.
    """
    edge = 1.0 if sign > 0 else 0.0
    at_edge = (h == edge) & (low == 0.0)
    choices = choices[~at_edge[q.node_of[q.model[0][choices]]]]
    vh, vl = q.states_values(h, low)
    r, err, _ = q.excess(choices, vh, vl)
    return bool(np.all(r + err <= 0.0)) if sign > 0 else bool(np.all(r - err >= 0.0))


def _bound(q: Quotient, ev: Evaluation, choices: np.ndarray, t: np.ndarray, sign: float):
    """``x + sign * eta * t`` for the least workable ``eta``, checked exactly on
    ``choices``, as float64 rounded outwards, or None.
    """
    vh, vl = q.states_values(ev.xh, ev.xl)
    low, high = _eta_range(q, choices, vh, vl, t, sign)
    if not low <= high:
        return None
    low = max(low, 1e-300)
    tries = [x for x in (2.0 * low, 16.0 * low, (low + high) / 2, low) if low <= x <= high and np.isfinite(x)]
    for eta in tries:
        h, lo = dd_scaled(ev.xh, ev.xl, sign * eta, t)
        if sign > 0:
            h, lo = _cap(h, lo)
        else:
            under = (h < 0.0) | ((h == 0.0) & (lo < 0))
            h, lo = np.where(under, 0.0, h), np.where(under, 0.0, lo)
        if _check(q, choices, h, lo, sign):
            return round_up(h, lo) if sign > 0 else round_down(h, lo)
    return None


def _cap(h: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Double-double values capped at 1 (a capped pre-fixed point stays one: ``B`` is
    monotone and ``B(1) <= 1``).
    """
    over = (h > 1.0) | ((h == 1.0) & (lo > 0))
    return np.where(over, 1.0, h), np.where(over, 0.0, lo)


def chain_bounds(q: Quotient) -> Certified | None:
    """Certified bounds on the values of a chain whose nodes each have one exit."""
    sigma = np.arange(q.n_nodes, dtype=np.int64)
    if len(q.exits) != q.n_nodes:
        raise ValueError("chain_bounds needs one exit per node")
    ev = evaluate(q, sigma)
    if ev is None:
        return None
    lower = _bound(q, ev, q.exits, ev.moves, -1.0)
    upper = _bound(q, ev, q.exits, ev.moves, +1.0)
    if lower is None or upper is None:
        return None
    return Certified(lower=np.maximum(lower, 0.0), upper=np.minimum(upper, 1.0), evaluation=ev)


def _gains(q: Quotient, ev: Evaluation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per exit, its conditional gain ``B_c(x) - x`` at the policy's values, a bound on
    how much of it the values' own error can explain, and the gain's rounding bound.
    """
    vh, vl = q.states_values(ev.xh, ev.xl)
    r, err, m = q.excess(q.exits, vh, vl)
    # The values are within about residual * moves of the policy's true values; a
    # gain compares two such values.
    width = float(np.max(ev.estimate * ev.moves, initial=0.0))
    return r / m, 4.0 * width + err / m + 1e-30, err / m


def _best_exits(q: Quotient, score: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per node with an allowed exit, the allowed exit of the highest score."""
    s = np.where(allowed, score, -np.inf)
    top = np.full(q.n_nodes, -np.inf)
    np.maximum.at(top, q.exit_node, s)
    pick = np.flatnonzero(allowed & (s >= top[q.exit_node]))
    nodes, first = np.unique(q.exit_node[pick], return_index=True)
    return nodes, pick[first]


def _as_model(q: Quotient):
    """The quotient as a :class:`~deepqsq.exact.attractor.ChoiceModel`: its nodes, one
    extra state for the settled states of value 1, its exits as choices.
    """
    from deepqsq.exact.attractor import ChoiceTables

    P = q.P.tocsr()
    k = len(q.exits)
    rows = np.repeat(np.arange(k), np.diff(P.indptr))
    good = q.b > 0
    rows = np.r_[rows, np.flatnonzero(good)]
    dst = np.r_[P.indices, np.full(int(good.sum()), q.n_nodes)]
    prob = np.r_[P.data, q.b[good]]
    order = np.argsort(rows, kind="stable")
    rows, dst, prob = rows[order], dst[order], prob[order]
    tr_ptr = np.r_[0, np.cumsum(np.bincount(rows, minlength=k))].astype(np.int64)
    choice_ptr = np.r_[q.exit_ptr, q.exit_ptr[-1]].astype(np.int64)
    return ChoiceTables(choice_ptr, tr_ptr, dst.astype(np.int64), prob, q.exit_node, rows.astype(np.int64))


def initial_policy(q: Quotient, lower: np.ndarray, window: float = 1e-12) -> np.ndarray:
    """Per node, an exit whose conditional value under the per-node lower bounds is
    within ``window`` of the best, chosen by the attractor towards the settled states
    of value 1 (most probable paths), so that the first policy does not drift.
    """
    from deepqsq.exact.attractor import attractor

    score = q.b + q.P @ lower
    top = np.full(q.n_nodes, -np.inf)
    np.maximum.at(top, q.exit_node, score)
    allowed = score >= top[q.exit_node] - window
    model = _as_model(q)
    goal = np.zeros(q.n_nodes + 1, dtype=bool)
    goal[-1] = True
    todo = ~goal
    pick = attractor(model, allowed, goal, todo)[:-1]
    nodes, best = _best_exits(q, score, np.ones(len(q.exits), dtype=bool))
    sigma = np.array(q.exit_ptr[:-1])
    sigma[nodes] = best
    return np.where(pick >= 0, pick, sigma)


def policy_iteration(q: Quotient, sigma: np.ndarray, deadline: float, max_rounds: int = 200):
    """Improve ``sigma`` until no exit gains more than the values' error.

    Returns:
        ``(evaluation, gains, noise)`` of the last policy, or None if an evaluation
        failed or the time ran out.

    """
    for rounds in range(max_rounds):
        ev = evaluate(q, sigma)
        if ev is None and rounds == 0:
            # The first policy's chain is too ill-conditioned: start again from the
            # most probable paths towards the settled states of value 1.
            sigma = initial_policy(q, np.zeros(q.n_nodes), window=np.inf)
            ev = evaluate(q, sigma)
        if ev is None:
            return None
        gain, noise, rounding = _gains(q, ev)
        better = gain > noise
        if not better.any():
            return ev, gain, rounding
        if time.monotonic() > deadline:
            return None
        nodes, pick = _best_exits(q, gain, better)
        sigma = sigma.copy()
        sigma[nodes] = pick
    return None


class Closed(Exception):
    """A policy of the slack problem stays in a set of nodes forever (only possible on
    a coarsened quotient, whose merged nodes hide moves that leave them).

    Attributes:
        nodes: bool ``(n_nodes,)``: the closed nodes' bottom classes, to be merged.

    """

    def __init__(self, nodes: np.ndarray):
        super().__init__("closed class")
        self.nodes = nodes


def _closed(q: Quotient, sigma: np.ndarray) -> np.ndarray:
    """int64 ``(n_nodes,)``: a label per bottom strongly connected class of ``sigma``'s
    chain that never leaves the nodes, -1 elsewhere.
    """
    from deepqsq.graphs import backward_reachable, strongly_connected

    P = q.P[sigma].tocoo()
    leaving = q.leaves[sigma]
    can = backward_reachable(q.n_nodes, P.row, P.col, leaving)
    stuck = ~can
    keep = stuck[P.row] & stuck[P.col]
    _, label = strongly_connected(q.n_nodes, P.row[keep], P.col[keep])
    out = np.where(stuck, label, -1)
    # Only bottom classes: drop classes with an edge to another class.
    src, dst = P.row[keep], P.col[keep]
    cross = label[src] != label[dst]
    bad = np.zeros(q.n_nodes, dtype=bool)
    bad[label[src[cross]]] = True
    return np.where((out >= 0) & ~bad[np.maximum(out, 0)], out, -1)


def _cycles(q: Quotient, sigma: np.ndarray, among: np.ndarray) -> np.ndarray:
    """int64 ``(n_nodes,)``: a label per strongly connected class (with a cycle) of
    ``sigma``'s chain restricted to the nodes ``among``, -1 elsewhere.
    """
    from deepqsq.graphs import strongly_connected

    P = q.P[sigma].tocoo()
    keep = among[P.row] & among[P.col]
    src, dst = P.row[keep], P.col[keep]
    _, label = strongly_connected(q.n_nodes, src, dst)
    cyclic = np.zeros(q.n_nodes, dtype=bool)
    cyclic[label[src[label[src] == label[dst]]]] = True
    return np.where(among & cyclic[label], label, -1)


def slack(q: Quotient, gain: np.ndarray, noise: np.ndarray, sigma: np.ndarray, deadline: float) -> np.ndarray | None:
    """A slack ``w >= 0`` per node with ``w(v) >= gain(c) + noise(c) + P_c w`` for every exit
    ``c`` of ``v``, so that ``x + w`` is a pre-fixed point of the Bellman operator.

    ``w`` is the optimal value of the *total reward* problem on the quotient with reward
    ``gain(c) + 2 noise(c)`` per move, solved by policy iteration in float64 from
    ``sigma``. Its values are tiny (the gains of the optimal policy's ties are at the
    noise level), so float64's relative rounding is far below the margin ``noise`` the
    check needs.

    Returns:
        float64 ``(n_nodes,)``, or None if time ran out or the iteration did not settle.

    Raises:
        Closed: If a policy keeps to a set of nodes forever (reward without end).

    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    reward = gain + 2.0 * noise
    eye = sp.identity(q.n_nodes, format="csc")
    for _ in range(200):
        closed = _closed(q, sigma)
        if (closed >= 0).any():
            raise Closed(closed)
        try:
            lu = spla.splu((eye - q.P[sigma].tocsc()).tocsc())
        except (RuntimeError, ValueError):
            return None
        w = lu.solve(reward[sigma])
        moves = lu.solve(np.ones(q.n_nodes))
        drift = ~np.isfinite(moves) | (moves < 1.0 - 1e-6) | (moves > MAX_MOVES)
        if drift.any():
            # A nearly closed class: its numbers are rounding noise. Merge it.
            merged = _cycles(q, sigma, drift)
            if (merged >= 0).any():
                raise Closed(merged)
            return None
        if not np.all(np.isfinite(w)):
            return None
        cand = reward + q.P @ w
        scale = 1e-15 * float(np.max(np.abs(w), initial=0.0))
        better = cand > w[q.exit_node] + np.maximum(noise / 2, scale)
        if not better.any():
            return np.maximum(w, 0.0)
        if time.monotonic() > deadline:
            return None
        nodes, pick = _best_exits(q, cand, better)
        sigma = sigma.copy()
        sigma[nodes] = pick
    return None


def plateaus(q: Quotient, ev: Evaluation, gain: np.ndarray, tol: float) -> np.ndarray:
    """int64 ``(n_nodes,)``: a group per node, the strongly connected sets of nodes linked
    by exits that tie with the optimum (gain above ``-tol``) between nodes whose values
    differ by at most ``tol``.

    A plateau of equal values where tied choices drift for 10^16 moves before they
    leave would make any slack that grows per move useless; with the upper bound
    constant on the plateau, moves inside it drop out of the check exactly.
    """
    from deepqsq.graphs import strongly_connected

    rows = np.repeat(np.arange(len(q.exits)), np.diff(q.P.indptr))
    src = q.exit_node[rows]
    dst = q.P.indices
    diff = (ev.xh[dst] - ev.xh[src]) + (ev.xl[dst] - ev.xl[src])  # the high parts' difference is exact
    link = (gain[rows] >= -tol) & (np.abs(diff) <= tol)
    _, label = strongly_connected(q.n_nodes, src[link], dst[link])
    return label


def _upper(q: Quotient, ev: Evaluation, gain: np.ndarray, deadline: float, goal: float) -> np.ndarray | None:
    """A certified upper bound per node on maximal reachability, or None.

    ``u = x + w``, constant on :func:`plateaus` (their largest value), ``w`` the
    :func:`slack` of the plateau quotient; checked exactly on every exit. Where the
    slack's policy iteration finds plateaus that hide a closed (or nearly closed) class,
    the class is merged into one plateau and the slack computed again. The plateau
    tolerances are tried in turn until ``u`` is within ``goal`` of the values; the
    tightest bound found is returned.
    """
    best, best_width = None, np.inf
    for tol in PLATEAUS:
        group = plateaus(q, ev, gain, tol)
        upper = None
        for _ in range(MERGES):
            try:
                upper = _upper_on(q, ev, group, deadline)
                break
            except Closed as closed:
                merged = closed.nodes[group]
                fresh = int(group.max()) + 1
                group = np.where(merged >= 0, fresh + merged, group)
                _, group = np.unique(group, return_inverse=True)
                group = group.ravel()
        if upper is not None:
            width = float(np.max(upper - ev.xh, initial=0.0))
            if width < best_width:
                best, best_width = upper, width
            if width <= goal:
                break
        if time.monotonic() > deadline:
            break
    return best


def _upper_on(q: Quotient, ev: Evaluation, group: np.ndarray, deadline: float) -> np.ndarray | None:
    """:func:`_upper` for one grouping of the nodes."""
    inside = q.node_of >= 0
    node_of = np.where(inside, group[np.maximum(q.node_of, 0)], -1)
    cs, tr_ptr, tr_dst, tr_prob = q.model
    q2 = quotient(cs, tr_ptr, tr_dst, tr_prob, node_of, q.base)
    # The group's value: its members' largest (double-double order).
    order = np.lexsort((ev.xl, ev.xh, group))
    last = np.r_[group[order][1:] != group[order][:-1], True]
    xh2 = np.zeros(q2.n_nodes)
    xl2 = np.zeros(q2.n_nodes)
    xh2[group[order][last]] = ev.xh[order][last]
    xl2[group[order][last]] = ev.xl[order][last]
    vh, vl = q2.states_values(xh2, xl2)
    r, err, m = q2.excess(q2.exits, vh, vl)
    gain2, rounding = r / m, err / m
    # The slack's policy iteration starts from near-best exits that head for the
    # settled states (an attractor), not from drifting ones.
    sigma2 = initial_policy(q2, xh2)
    margin = SLACK_MARGIN
    for _ in range(4):
        w = slack(q2, gain2, rounding + margin, sigma2, deadline)
        if w is None:
            return None
        h, lo = _cap(*dd_add(xh2, xl2, w))
        if _check(q2, q2.exits, h, lo, +1.0):
            return round_up(h, lo)[group]
        # The slack's float64 rounding (relative 1e-16) must stay below the margin.
        margin = max(16.0 * margin, 1e-15 * float(np.max(w, initial=0.0)))
    return None


def max_reach_bounds(q: Quotient, lower: np.ndarray, deadline: float, goal: float = 1e-10) -> Certified | None:
    """Certified bounds on maximal reachability per node, and an optimal policy.

    Args:
        q: The quotient (settled values 1 on the target side, 0 elsewhere).
        lower: float64 ``(n_nodes,)``: lower bounds that pick the first policy.
        deadline: ``time.monotonic()`` after which to give up.
        goal: The width between values and upper bound that ends the search for a
            tighter upper bound.

    Returns:
        The bounds (``lower``: of the returned policy's value; ``upper``: of the
        maximum), or None if an evaluation or the certificate failed.

    """
    found = policy_iteration(q, initial_policy(q, lower), deadline)
    if found is None:
        return None
    ev, gain, rounding = found
    low = _bound(q, ev, q.exits[ev.sigma], ev.moves, -1.0)
    if low is None:
        return None
    upper = _upper(q, ev, gain, deadline, goal)
    if upper is None:
        return None
    return Certified(lower=np.maximum(low, 0.0), upper=np.minimum(upper, 1.0), evaluation=ev)
