"""Maximal end components (compiled): repeated SCC decomposition of the active choices.

An end component is a set of states with, in each, a non-empty set of choices whose
successors all stay in the set, strongly connected under those choices. The maximal
ones come from the classic refinement: drop every choice that can leave the states
that still have choices, or that can leave its own strongly connected component, and
repeat until nothing is dropped (Baier and Katoen, Algorithm 47). Each round is one
iterative Tarjan pass in numba, so a 240,000-state product that needs 150 rounds is
decomposed in well under a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class EndComponents:
    """MEC decomposition.

    Attributes:
        label: int64 ``(n,)``: MEC index of each state, -1 outside every MEC.
        choice_in: bool ``(n_choices,)``: the choice belongs to its state's MEC.
        accepting: bool ``(n_mecs,)``: the MEC has a choice with an accepting transition
            (all False for models without ``tr_acc``).

    """

    label: np.ndarray
    choice_in: np.ndarray
    accepting: np.ndarray

    @property
    def target(self) -> np.ndarray:
        """bool ``(n,)``: states in accepting MECs."""
        return (self.label >= 0) & self.accepting[np.maximum(self.label, 0)]


def end_components(p, active: np.ndarray | None = None) -> EndComponents:
    """Maximal end components of the model (of the sub-MDP of ``active`` choices)."""
    active_choice = np.ones(p.n_choices, dtype=bool) if active is None else np.asarray(active, dtype=bool).copy()
    comp = _mec(
        p.n_states,
        p.choice_ptr.astype(np.int64),
        p.tr_ptr.astype(np.int64),
        p.tr_dst.astype(np.int64),
        active_choice,
    )
    has = np.zeros(p.n_states, dtype=bool)
    has[p.choice_state[active_choice]] = True
    label = np.full(p.n_states, -1, dtype=np.int64)
    _, label[has] = np.unique(comp[has], return_inverse=True)
    n_mecs = int(label.max(initial=-1)) + 1
    accepting = np.zeros(n_mecs, dtype=bool)
    if hasattr(p, "tr_acc"):
        acc_choice = np.zeros(p.n_choices, dtype=bool)
        acc_choice[p.tr_choice[p.tr_acc]] = True
        acc_choice &= active_choice
        accepting[label[p.choice_state[acc_choice]]] = True
    return EndComponents(label=label, choice_in=active_choice, accepting=accepting)


@njit(cache=True)
def _mec(n, choice_ptr, tr_ptr, tr_dst, active):
    """Refine ``active`` (in place) to the choices of maximal end components; returns
    the SCC index of every state (meaningful for states that keep a choice).

    After the first round only the components that lost a choice are decomposed
    again: every remaining choice stays inside its component, so nothing else changes.
    """
    comp = np.full(n, -1, dtype=np.int64)
    dirty = np.ones(n, dtype=np.bool_)
    n_comp = _tarjan(n, choice_ptr, tr_ptr, tr_dst, active, comp, dirty, 0)
    has = np.zeros(n, dtype=np.bool_)
    for x in range(n):
        for c in range(choice_ptr[x], choice_ptr[x + 1]):
            if active[c]:
                has[x] = True
                break
    while True:
        hit = np.zeros(n_comp, dtype=np.bool_)
        changed = False
        for x in range(n):
            if not dirty[x]:
                continue
            for c in range(choice_ptr[x], choice_ptr[x + 1]):
                if not active[c]:
                    continue
                for t in range(tr_ptr[c], tr_ptr[c + 1]):
                    y = tr_dst[t]
                    if comp[y] != comp[x] or not has[y]:
                        active[c] = False
                        changed = True
                        hit[comp[x]] = True
                        break
            if has[x]:
                keep = False
                for c in range(choice_ptr[x], choice_ptr[x + 1]):
                    if active[c]:
                        keep = True
                        break
                has[x] = keep
        if not changed:
            return comp
        for x in range(n):
            dirty[x] = hit[comp[x]]
        n_comp = _tarjan(n, choice_ptr, tr_ptr, tr_dst, active, comp, dirty, n_comp)


@njit(cache=True)
def _tarjan(n, choice_ptr, tr_ptr, tr_dst, active, comp, dirty, first):
    """Strongly connected components of the graph of the active choices among the
    ``dirty`` states (iterative Tarjan; active choices of dirty states lead only to
    dirty states); writes component indices from ``first`` on into ``comp`` and
    returns the next free index.
    """
    index = np.full(n, -1, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    on_stack = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    # Call stack: node, current choice, current transition.
    frames = np.empty((3, n), dtype=np.int64)
    cs_node, cs_choice, cs_tr = frames[0], frames[1], frames[2]
    counter = 0
    n_comp = first
    top = 0
    for root in range(n):
        if index[root] >= 0 or not dirty[root]:
            continue
        depth, counter, top = _push(root, -1, counter, top, choice_ptr, tr_ptr, frames, index, low, stack, on_stack)
        while depth >= 0:
            x = cs_node[depth]
            c = cs_choice[depth]
            t = cs_tr[depth]
            descended = False
            while c < choice_ptr[x + 1]:
                if not active[c]:
                    c += 1
                    if c < choice_ptr[x + 1]:
                        t = tr_ptr[c]
                    continue
                if t < tr_ptr[c]:
                    t = tr_ptr[c]
                while t < tr_ptr[c + 1]:
                    y = tr_dst[t]
                    t += 1
                    if index[y] < 0:
                        cs_choice[depth] = c
                        cs_tr[depth] = t
                        depth, counter, top = _push(
                            y, depth, counter, top, choice_ptr, tr_ptr, frames, index, low, stack, on_stack
                        )
                        descended = True
                        break
                    elif on_stack[y] and index[y] < low[x]:
                        low[x] = index[y]
                if descended:
                    break
                c += 1
                if c < choice_ptr[x + 1]:
                    t = tr_ptr[c]
            if descended:
                continue
            # x is finished.
            if low[x] == index[x]:
                while True:
                    top -= 1
                    y = stack[top]
                    on_stack[y] = False
                    comp[y] = n_comp
                    if y == x:
                        break
                n_comp += 1
            depth -= 1
            if depth >= 0:
                parent = cs_node[depth]
                if low[x] < low[parent]:
                    low[parent] = low[x]
    return n_comp


@njit(cache=True, inline="always")
def _push(y, depth, counter, top, choice_ptr, tr_ptr, frames, index, low, stack, on_stack):
    """Tarjan: enter ``y`` (a new frame on the call stack, a new entry on the stack)."""
    depth += 1
    frames[0, depth] = y
    frames[1, depth] = choice_ptr[y]
    frames[2, depth] = tr_ptr[choice_ptr[y]] if choice_ptr[y] < choice_ptr[y + 1] else 0
    index[y] = counter
    low[y] = counter
    stack[top] = y
    on_stack[y] = True
    return depth, counter + 1, top + 1
