"""Does reward shaping change what the optimal policy satisfies? Exact answers.

The paper's shaping (Eq. 13-15, ``task.shaping: true``) pays ``γ_F (1 - r_F)`` for
the first non-accepting entry of each intermediate E-LDGBA state in a round; the
record of which states were entered, the shaping frontier ``T_Φ``, is not part of the
product state (docs/paper.md R4). Ng et al.'s invariance theorem therefore does not
apply as such. This module decides the question exactly on a given model:

1. :func:`augment` builds the E-LDGBA whose states are the pairs ``(e, T_Φ)``
   (reachable ones only, with a fresh pre-start state, since a reset sets ``T_Φ``
   to ``T_Φ0`` without the start state); on it the shaping bonus is a function of the transition, and the
   product with the environment is an ordinary MDP (:func:`build_product`).
2. :func:`optimal_policy` solves the discounted return (Eq. 11-12, plus the bonus)
   on such a product exactly, by policy iteration with sparse linear solves.
3. :func:`shaping_check` compares the exact satisfaction probability
   (:func:`~deepqsq.exact.evaluate.policy_satisfaction`) of the optimal policy
   without shaping, with the paper's shaping, and with a Markov potential shaping
   (:meth:`~deepqsq.product.task.Task.potential_values` on the model's letters; an
   analysis tool: the learners do not offer it), against Pmax.

A Markov potential ``Φ(e)`` with ``F = γ Φ(e') - Φ(e)`` on every transition, γ that
transition's own discount (Eq. 12; γ_F on ε-moves), telescopes along every run to
``-Φ(e_0)``, since the product of discounts tends to 0: every policy's shaped value
is its unshaped value minus ``Φ`` of the start, and the optimal policies coincide.
The paper's bonus has no such form; :func:`shaping_check` finds where it matters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from deepqsq.automata.eldgba import ELDGBA
from deepqsq.exact.evaluate import pmax, policy_satisfaction
from deepqsq.exact.product import ExactProduct, build_product
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.task import Task


@dataclass(frozen=True)
class Augmented:
    """The E-LDGBA over ``(e, T_Φ)`` pairs and its task.

    Attributes:
        task: A copy of the task whose automaton is the augmented one (no shaping of
            its own: the bonus is :attr:`bonus`).
        base: int64 ``(n,)``: the original E-LDGBA state ``e`` of each pair.
        tphi: int64 ``(n,)``: ``T_Φ`` of each pair, bit ``i`` for ``members[i]``.
        members: int64 ``(k,)``: the E-LDGBA states of ``T_Φ0``, in bit order.
        bonus: float64 ``(n, n_letters)``: Eq. 13 with Eq. 15 on each transition.

    """

    task: Task
    base: np.ndarray
    tphi: np.ndarray
    members: np.ndarray
    bonus: np.ndarray


def augment(task: Task) -> Augmented:
    """The product automaton of the task's E-LDGBA and the shaping frontier update.

    The update is the one the product applies (docs/product.md, "Shaping"): a
    completed round resets ``T_Φ`` to ``T_Φ0``; otherwise a non-accepting step into
    ``e'`` removes ``e'``; ε-moves leave ``T_Φ`` alone. State 0 is the pre-start
    state ``((q0, F), T_Φ0)``: its successor on the first letter carries ``T_Φ0``
    without the state entered, as a reset does (:func:`deepqsq.product.law.start`).

    Raises:
        ValueError: If the task ends episodes on acceptance (``on_accept: terminate``;
            not covered here).

    """
    if task.on_accept != "continue":
        raise ValueError("augment: only tasks with on_accept = continue")
    auto = task.automaton
    members = np.flatnonzero(task.shaping_initial)
    bit = np.zeros(auto.n_states, dtype=np.int64)
    bit[members] = 1 << np.arange(len(members), dtype=np.int64)
    full = int(bit.sum())
    n_letters = auto.next.shape[1]
    index: dict[tuple[int, int], int] = {(-1, full): 0}
    pairs = [(auto.initial, full)]
    rows_next, rows_eps, rows_bonus = [], [], []
    i = 0
    while i < len(pairs):
        e, t = pairs[i]
        pre = i == 0
        nxt = np.empty(n_letters, dtype=np.int64)
        bonus = np.zeros(n_letters)
        for letter in range(n_letters):
            e1 = int(auto.next[e, letter])
            acc, rnd = bool(auto.accepting[e, letter]), bool(auto.round[e, letter])
            if pre:  # a reset: T_Φ0 without the start state (deepqsq.product.law.start)
                t1 = full & ~int(bit[e1])
            elif rnd:
                t1 = full
            elif not acc:
                t1 = t & ~int(bit[e1])
            else:
                t1 = t
            if not pre:
                bonus[letter] = task.shaping_bonus(acc, bool(t & int(bit[e1])))
            nxt[letter] = _intern(index, pairs, e1, t1)
        eps = np.array([-1 if k < 0 else _intern(index, pairs, int(k), t) for k in auto.eps_next[e]], dtype=np.int64)
        rows_next.append(nxt)
        rows_eps.append(eps)
        rows_bonus.append(bonus)
        i += 1
    base = np.array([e for e, _ in pairs], dtype=np.int64)
    tphi = np.array([t for _, t in pairs], dtype=np.int64)
    arrays = {
        "q": auto.q[base].astype(np.int32),
        "frontier": auto.frontier[base].astype(np.int64),
        "next": np.array(rows_next, dtype=np.int32),
        "accepting": auto.accepting[base],
        "round": auto.round[base],
        "eps_next": np.array(rows_eps, dtype=np.int32).reshape(len(pairs), auto.n_eps),
    }
    # The pre-start state reads its first letter like (q0, F); it is never re-entered.
    aug = ELDGBA(ldgba=auto.ldgba, initial=0, **arrays)
    plain = dataclasses.replace(task, shaping=False)
    object.__setattr__(plain, "automaton", aug)
    return Augmented(task=plain, base=base, tphi=tphi, members=members, bonus=np.array(rows_bonus))


def _intern(index: dict, pairs: list, e: int, t: int) -> int:
    key = (e, t)
    if key not in index:
        index[key] = len(pairs)
        pairs.append(key)
    return index[key]


def transition_returns(p: ExactProduct, bonus: np.ndarray | None = None, potential: np.ndarray | None = None):
    """Per transition of ``p``: ``(reward, discount)`` of Eq. 11-12, plus shaping.

    Args:
        p: An exact product (of the task or of :func:`augment`'s task).
        bonus: Optional ``(n_eldgba, n_letters)`` bonus per automaton transition
            (:attr:`Augmented.bonus`).
        potential: Optional ``(n_eldgba,)`` Markov potential ``Φ(e)``: adds
            ``γ Φ(e') - Φ(e)`` with the transition's own discount γ (Eq. 12; γ_F on
            ε-moves).

    """
    task = p.task
    src = p.choice_state[p.tr_choice]
    eps = p.choice_action[p.tr_choice] >= p.model.n_actions
    reward = np.where(p.tr_acc, 1.0 - task.r_F, 0.0)
    discount = np.where(p.tr_acc, task.r_F, task.gamma_F)
    if bonus is not None:
        letters = p.model.letters(task.ldgba.aps)
        dst_s = p.env_state[p.tr_dst]
        b = bonus[p.eldgba[src], letters[np.maximum(dst_s, 0)]]
        reward = reward + np.where(eps | (dst_s < 0), 0.0, b)
    if potential is not None:
        reward = reward + discount * potential[p.eldgba[p.tr_dst]] - potential[p.eldgba[src]]
    return reward, discount


def optimal_policy(p: ExactProduct, reward: np.ndarray, discount: np.ndarray, max_iterations: int = 200):
    """An optimal deterministic policy of the discounted return, by policy iteration.

    Rejecting sinks are worth 0 (nothing is earned there, as in the learners).
    Evaluation solves ``(I - P_π Γ) V = r_π`` exactly (sparse LU); improvement keeps
    the current action unless another is better by more than ``1e-12 (1 + |V|)``,
    and otherwise takes the first best action in product-action order.

    Returns:
        ``(policy (n,), V (n,))``: product action per state (-1 in the collapsed
        sink) and its values.

    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n = p.n_states
    dead = p.rejected
    c_state = p.choice_state
    # Expected immediate reward per choice; the discounted kernel per choice.
    r_choice = np.bincount(p.tr_choice, weights=p.tr_prob * reward, minlength=p.n_choices)
    K = sp.csr_matrix((p.tr_prob * discount, p.tr_dst, p.tr_ptr), shape=(p.n_choices, n))
    chosen = p.choice_ptr[:-1].copy()  # the first choice of every state
    for _ in range(max_iterations):
        rows = K[chosen]
        A = sp.identity(n, format="csr") - sp.diags((~dead).astype(float)) @ rows
        b = np.where(dead, 0.0, r_choice[chosen])
        v = spla.spsolve(A.tocsc(), b)
        q = r_choice + K @ v
        best = np.full(n, -np.inf)
        np.maximum.at(best, c_state, q)
        tol = 1e-12 * (1.0 + np.abs(v))
        keep = q[chosen] >= best - tol
        good = np.flatnonzero(q >= best[c_state] - tol[c_state])
        first = np.full(n, p.n_choices, dtype=np.int64)
        np.minimum.at(first, c_state[good], good)
        new = np.where(keep | dead, chosen, first)
        if np.array_equal(new, chosen):
            return p.choice_action[chosen].copy(), v
        chosen = new
    raise RuntimeError(f"policy iteration did not settle in {max_iterations} iterations")


VARIANTS = ("unshaped", "paper", "potential")
"""The rewards :func:`shaping_check` compares: Eq. 11-12 alone, with the paper's
shaping (Eq. 13-15), with the Markov potential shaping."""


@dataclass(frozen=True)
class ShapingCheck:
    """Exact metrics of the optimal policy of each reward variant, from the model's
    initial distribution.

    Attributes:
        pmax: The best satisfaction probability (:func:`~deepqsq.exact.evaluate.pmax`).
        satisfaction: Per variant (:data:`VARIANTS`), the optimal policy's exact
            satisfaction probability.
        rounds: Per variant, its exact expected number of completed rounds within
            ``horizon`` steps (empty without a horizon).
        p_no_violation: Per variant, its exact probability of no violation within
            ``horizon`` steps (empty without a horizon).
        horizon: The horizon of ``rounds`` and ``p_no_violation``, or None.
        precision: Absolute precision of every probability above.

    """

    pmax: float
    satisfaction: dict[str, float]
    rounds: dict[str, float]
    p_no_violation: dict[str, float]
    horizon: int | None
    precision: float

    @property
    def paper_invariant(self) -> bool:
        """The paper's shaping left the optimal policy's satisfaction (and the horizon
        metrics, when computed) unchanged, within the precision.
        """
        tol = 2 * self.precision + 1e-9
        same = abs(self.satisfaction["paper"] - self.satisfaction["unshaped"]) <= tol
        for m in (self.rounds, self.p_no_violation):
            if m:
                same &= abs(m["paper"] - m["unshaped"]) <= tol * max(1.0, abs(m["unshaped"]))
        return bool(same)


def shaping_check(model: ExplicitMDP, task: Task, horizon: int | None = None, precision: float = 1e-9) -> ShapingCheck:
    """The optimal policy of each reward variant (:data:`VARIANTS`), evaluated exactly.

    Args:
        model: The environment model.
        task: The task (its own ``shaping`` setting is ignored).
        horizon: Also compare expected rounds and no-violation probabilities within
            this many steps (for tasks with Pmax 0, such as the paper's Example 2).
        precision: Of the satisfaction probabilities.

    """
    import warnings

    from deepqsq.exact.evaluate import PmaxZeroWarning, horizon_metrics

    base = dataclasses.replace(task, shaping=False)
    p = build_product(model, base)
    aug = augment(base)
    pa = build_product(model, aug.task)
    setups = {
        "unshaped": (p, transition_returns(p)),
        "paper": (pa, transition_returns(pa, bonus=aug.bonus)),
        "potential": (p, transition_returns(p, potential=base.potential_values(model.letters(base.ldgba.aps)))),
    }
    sat, rounds, safe = {}, {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PmaxZeroWarning)
        for name, (prod, (r, g)) in setups.items():
            policy, _ = optimal_policy(prod, r, g)
            sat[name] = policy_satisfaction(prod, policy, precision=precision, warn=False).probability
            if horizon is not None:
                h = horizon_metrics(prod, policy, horizon, precision=precision, warn=False)
                rounds[name], safe[name] = h.expected_rounds, h.p_safe
        best = pmax(model, base, precision=precision, warn=False).pmax
    return ShapingCheck(best, sat, rounds, safe, horizon, precision)
