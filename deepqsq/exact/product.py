"""The explicit product MDP ``P = M x A_phi`` (Definition 4) for exact evaluation.

Product states are the reachable pairs ``(s, e)`` of an environment state and an
E-LDGBA state, entered from the start pairs ``(s, delta((q0, F), L(s)))``. The pairs
of the (absorbing) violation sink are collapsed into one state: nothing can be
earned or lost there, and the evaluator only needs their probability mass. Reject
sinks stay explicit: the safety part is still watched there, so they can move on to
the violation sink.

Storage is CSR over *choices*: product state ``x`` owns the choices
``choice_ptr[x]:choice_ptr[x+1]``, choice ``c`` is product action
``choice_action[c]`` (env actions ``0..A-1``, ε-actions ``A..A+n_eps-1``, ``-1`` for
the collapsed violation sink's self-loop) and has transitions ``tr_ptr[c]:tr_ptr[c+1]`` to
``tr_dst`` with probabilities ``tr_prob`` and flags ``tr_acc`` (accepting, Eq. 11) and
``tr_round`` (a round completes).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.task import Task


@dataclass(frozen=True, eq=False)
class ExactProduct:
    """The reachable product MDP.

    Attributes:
        model: The environment model.
        task: The task.
        env_state: int64 ``(n,)``: ``s`` of each product state (-1 for the collapsed sink).
        eldgba: int64 ``(n,)``: ``e`` of each product state.
        start: int64 ``(n_env_states,)``: the product state an episode starting in
            ``s`` begins in.
        choice_ptr, choice_action, tr_ptr, tr_dst, tr_prob, tr_acc, tr_round: CSR
            tables (module docstring).
        violation: bool ``(n,)``: the collapsed violation sink.
        rejected: bool ``(n,)``: the automaton is in a rejecting sink (reject or violation).

    """

    model: ExplicitMDP
    task: Task
    env_state: np.ndarray
    eldgba: np.ndarray
    start: np.ndarray
    choice_ptr: np.ndarray
    choice_action: np.ndarray
    tr_ptr: np.ndarray
    tr_dst: np.ndarray
    tr_prob: np.ndarray
    tr_acc: np.ndarray
    tr_round: np.ndarray
    violation: np.ndarray
    rejected: np.ndarray

    @property
    def n_states(self) -> int:
        """Number of product states."""
        return int(self.env_state.shape[0])

    @property
    def n_choices(self) -> int:
        """Number of (state, action) pairs."""
        return int(self.choice_action.shape[0])

    @property
    def n_actions(self) -> int:
        """``A + n_eps``."""
        return self.model.n_actions + self.task.automaton.n_eps

    @property
    def collapsed(self) -> np.ndarray:
        """bool ``(n,)``: the collapsed violation sink (no environment state)."""
        return self.env_state < 0

    @cached_property
    def choice_state(self) -> np.ndarray:
        """int64 ``(n_choices,)``: the state owning each choice."""
        return np.repeat(np.arange(self.n_states), np.diff(self.choice_ptr))

    @cached_property
    def tr_choice(self) -> np.ndarray:
        """int64 ``(n_transitions,)``: the choice owning each transition."""
        return np.repeat(np.arange(self.n_choices), np.diff(self.tr_ptr))

    @cached_property
    def matrix(self):
        """Scipy CSR ``(n_choices, n_states)`` of transition probabilities."""
        import scipy.sparse as sp

        return sp.csr_matrix((self.tr_prob, self.tr_dst, self.tr_ptr), shape=(self.n_choices, self.n_states))

    @cached_property
    def initial_distribution(self) -> np.ndarray:
        """float64 ``(n,)``: the model's initial distribution on product states."""
        out = np.zeros(self.n_states)
        np.add.at(out, self.start, self.model.initial)
        return out

    @cached_property
    def _lookup(self) -> dict[tuple[int, int], int]:
        return {(int(s), int(e)): x for x, (s, e) in enumerate(zip(self.env_state, self.eldgba, strict=True))}

    def index(self, s: int, e: int) -> int:
        """The product state of ``(s, e)``; the violation sink's pairs map to its one
        collapsed state (reject sinks stay explicit, see the module docstring).

        Raises:
            KeyError: If the pair is not reachable.

        """
        auto = self.task.automaton
        if auto.violation[e]:
            return self._lookup[(-1, int(np.flatnonzero(auto.violation)[0]))]
        return self._lookup[(int(s), int(e))]

    def action_mask(self) -> np.ndarray:
        """bool ``(n, A + n_eps)``: available product actions per state (none in the collapsed sink)."""
        out = np.zeros((self.n_states, self.n_actions), dtype=bool)
        real = self.choice_action >= 0
        out[self.choice_state[real], self.choice_action[real]] = True
        return out

    def choices_of(self, policy: np.ndarray) -> np.ndarray:
        """Map a deterministic policy (product action per state) to choice indices.

        Raises:
            ValueError: If an action is not available in its state.

        """
        policy = np.asarray(policy, dtype=np.int64)
        if policy.shape != (self.n_states,):
            raise ValueError(f"policy has shape {policy.shape}, expected ({self.n_states},)")
        # Column n_actions holds the collapsed sink's self-loop (its action is -1).
        table = np.full((self.n_states, self.n_actions + 1), -1, dtype=np.int64)
        table[self.choice_state, self.choice_action] = np.arange(self.n_choices)
        is_sink = self.collapsed
        col = np.where(is_sink, self.n_actions, np.clip(policy, 0, self.n_actions - 1))
        out = table[np.arange(self.n_states), col]
        bad = np.flatnonzero((out < 0) | ((policy < 0) & ~is_sink) | ((policy >= self.n_actions) & ~is_sink))
        if len(bad):
            x = int(bad[0])
            raise ValueError(f"policy picks unavailable action {int(policy[x])} in product state {x}")
        return out


def _ranges(lo: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(lo[i], lo[i] + counts[i])`` for all ``i``."""
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(lo, counts) + offsets


def build_product(model: ExplicitMDP, task: Task, from_states: str = "all") -> ExactProduct:
    """Enumerate the reachable product MDP.

    Args:
        model: The environment's exact model.
        task: The compiled task.
        from_states: ``"all"`` (start pairs of every environment state, so values per
            state are available) or ``"initial"`` (only the initial distribution's).

    """
    auto = task.automaton
    n_s, n_a, n_e = model.n_states, model.n_actions, auto.n_states
    letters = model.letters(task.ldgba.aps)
    start_e = auto.next[auto.initial, letters]
    viol_e = auto.violation

    def code(s: np.ndarray, e: np.ndarray) -> np.ndarray:  # -1: the collapsed violation sink
        return np.where(viol_e[e], -1, s * n_e + e)

    starts = np.arange(n_s) if from_states == "all" else model.start_states
    start_codes = code(starts, start_e[starts])
    # Per (s, a) successor lists from the model (sorted by src, act).
    sa = model.src * n_a + model.act
    sa_ptr = np.searchsorted(sa, np.arange(n_s * n_a + 1))
    # Breadth-first closure; a bitmap over codes (+1 for the sink code).
    seen = np.zeros(n_s * n_e + 1, dtype=bool)
    frontier = np.unique(start_codes)
    seen[frontier + 1] = True
    while len(frontier):
        live = frontier[frontier >= 0]
        s, e = np.divmod(live, n_e)
        # Env successors: every transition out of s, read with e.
        lo, hi = sa_ptr[s * n_a], sa_ptr[s * n_a + n_a]
        t_idx = _ranges(lo, hi - lo)
        e_rep = np.repeat(e, hi - lo)
        d = model.dst[t_idx]
        succ = code(d, auto.next[e_rep, letters[d]])
        eps = auto.eps_next[e] if auto.n_eps else np.zeros((len(e), 0), dtype=np.int64)
        es, ek = np.nonzero(eps >= 0)
        succ = np.concatenate([succ, code(s[es], eps[es, ek])])
        frontier = np.unique(succ[~seen[succ + 1]])
        seen[frontier + 1] = True
    known = np.flatnonzero(seen) - 1
    # Number states: the collapsed sink first (its code -1 sorts first), then the pairs.
    codes = known
    n = len(codes)
    live_mask = codes >= 0
    env_state = np.where(live_mask, codes // n_e, -1)
    eldgba = np.where(live_mask, codes % n_e, 0)
    if (~live_mask).any():
        eldgba[~live_mask] = int(np.flatnonzero(viol_e)[0])

    def index_of(c: np.ndarray) -> np.ndarray:
        return np.searchsorted(codes, c)

    # Choices: env actions available in s, then ε-actions; sinks one self-loop.
    ch_state, ch_action = [], []
    live_idx = np.flatnonzero(live_mask)
    s_l, e_l = env_state[live_idx], eldgba[live_idx]
    avail = model.available[s_l]  # (L, A)
    xs, acts = np.nonzero(avail)
    ch_state.append(live_idx[xs])
    ch_action.append(acts)
    if auto.n_eps:
        eps_l = auto.eps_next[e_l]
        xe, ke = np.nonzero(eps_l >= 0)
        ch_state.append(live_idx[xe])
        ch_action.append(n_a + ke)
    sink_idx = np.flatnonzero(~live_mask)
    ch_state.append(sink_idx)
    ch_action.append(np.full(len(sink_idx), -1))
    ch_state = np.concatenate(ch_state)
    ch_action = np.concatenate(ch_action)
    order = np.lexsort((ch_action, ch_state))
    ch_state, ch_action = ch_state[order], ch_action[order]
    n_ch = len(ch_state)
    # Transitions per choice.
    s_c = env_state[ch_state]
    e_c = eldgba[ch_state]
    is_env = ch_action >= 0
    is_env &= ch_action < n_a
    env_ch = np.flatnonzero(is_env)
    pair = s_c[env_ch] * n_a + ch_action[env_ch]
    lo, hi = sa_ptr[pair], sa_ptr[pair + 1]
    counts_env = hi - lo
    t_idx = _ranges(lo, counts_env)
    e_rep = np.repeat(e_c[env_ch], counts_env)
    d = model.dst[t_idx]
    lt = letters[d]
    env_dst = index_of(code(d, auto.next[e_rep, lt]))
    env_prob = model.prob[t_idx]
    env_acc = auto.accepting[e_rep, lt]
    env_round = auto.round[e_rep, lt]
    env_owner = np.repeat(env_ch, counts_env)
    eps_ch = np.flatnonzero(ch_action >= n_a)
    eps_dst = (
        index_of(code(s_c[eps_ch], auto.eps_next[e_c[eps_ch], ch_action[eps_ch] - n_a]))
        if len(eps_ch)
        else np.zeros(0, dtype=np.int64)
    )
    sink_ch = np.flatnonzero(ch_action < 0)
    owner = np.concatenate([env_owner, eps_ch, sink_ch])
    dst = np.concatenate([env_dst, eps_dst, ch_state[sink_ch]])
    prob = np.concatenate([env_prob, np.ones(len(eps_ch)), np.ones(len(sink_ch))])
    acc = np.concatenate([env_acc, np.zeros(len(eps_ch) + len(sink_ch), dtype=bool)])
    rnd = np.concatenate([env_round, np.zeros(len(eps_ch) + len(sink_ch), dtype=bool)])
    order = np.lexsort((dst, owner))
    owner, dst, prob, acc, rnd = owner[order], dst[order], prob[order], acc[order], rnd[order]
    tr_ptr = np.searchsorted(owner, np.arange(n_ch + 1))
    choice_ptr = np.searchsorted(ch_state, np.arange(n + 1))
    violation = ~live_mask
    rejected = auto.sink[eldgba]
    start = index_of(code(np.arange(n_s), start_e))
    if from_states != "all":
        reached = np.isin(code(np.arange(n_s), start_e), codes)
        start = np.where(reached, start, -1)
    return ExactProduct(
        model=model,
        task=task,
        env_state=env_state,
        eldgba=eldgba,
        start=start,
        choice_ptr=choice_ptr,
        choice_action=ch_action,
        tr_ptr=tr_ptr,
        tr_dst=dst,
        tr_prob=prob,
        tr_acc=acc,
        tr_round=rnd,
        violation=violation,
        rejected=rejected,
    )
