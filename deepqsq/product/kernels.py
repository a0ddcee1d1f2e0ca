"""Compiled product steps (numba): one run's step of Definition 4 as plain code.

These functions are the single implementation of a product step on an exact model:
the tabular training kernel calls them inside its loop, and :func:`step_batch` for a
batch of runs (checked against the numpy law of the batched product,
:class:`~deepqsq.product.vector.VectorProduct`, in ``tests/test_product_law.py``). They read only the tables of
:class:`ProductTables`, built once by :func:`product_tables`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.task import Task


class ProductTables(NamedTuple):
    """Everything a product step reads, as arrays (a numba-friendly named tuple).

    Attributes:
        nxt, cum: ``(S, A, K)`` padded successors and cumulative probabilities of the
            model (:meth:`ExplicitMDP.sample_next`).
        available: bool ``(S, A)``.
        letters: int64 ``(S,)``: each state's letter over the task's propositions.
        unsafe: bool ``(S,)``: ``L(s) ∩ L_us ≠ ∅``.
        start_e: int64 ``(S,)``: the E-LDGBA state after reading ``L(s)`` from ``(q0, F)``.
        next, accepting, round_: ``(E, letters)`` E-LDGBA tables.
        eps_next: ``(E, n_eps)``; sink, violation: bool ``(E,)``.
        reward, discount: ``(E, letters)``: Eq. 11 and Eq. 12.
        shaping: Shaping enabled; shaping_initial: bool ``(E,)`` ``T_Phi0``;
            bonus: ``gamma_F * (1 - r_F)``.
        gamma_F: The discount of ε-moves.
        terminate_on_sink: Episodes end in rejecting sinks.
        terminal: bool ``(E,)``: entering the state ends the episode (:attr:`Task.terminal`).
        done: bool ``(E,)``: the task is done there (:attr:`Task.done`).

    """

    nxt: np.ndarray
    cum: np.ndarray
    available: np.ndarray
    letters: np.ndarray
    unsafe: np.ndarray
    start_e: np.ndarray
    next: np.ndarray
    accepting: np.ndarray
    round_: np.ndarray
    eps_next: np.ndarray
    sink: np.ndarray
    violation: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    shaping: bool
    shaping_initial: np.ndarray
    bonus: float
    gamma_F: float
    terminate_on_sink: bool
    terminal: np.ndarray
    done: np.ndarray


def product_tables(model: ExplicitMDP, task: Task) -> ProductTables:
    """The tables of ``model x task``."""
    auto = task.automaton
    nxt, cum = model._padded
    letters = model.letters(task.ldgba.aps)
    eps = auto.eps_next if auto.n_eps else np.full((auto.n_states, 1), -1, dtype=np.int32)
    return ProductTables(
        nxt=nxt,
        cum=cum,
        available=model.available,
        letters=letters,
        unsafe=model.label_mask(task.unsafe),
        start_e=auto.next[auto.initial, letters].astype(np.int64),
        next=auto.next,
        accepting=auto.accepting,
        round_=auto.round,
        eps_next=eps,
        sink=auto.sink,
        violation=auto.violation,
        reward=task.reward_table,
        discount=task.discount_table,
        shaping=bool(task.shaping),
        shaping_initial=task.shaping_initial,
        bonus=float(task.gamma_F * task.potential),
        gamma_F=float(task.gamma_F),
        terminate_on_sink=bool(task.terminate_on_sink),
        terminal=task.terminal,
        done=np.ascontiguousarray(task.done, dtype=np.bool_),
    )


# Performance note: the helpers used in the training kernel are inlined by numba
# (inline="always") and each has a single return statement: with several returns the
# inlined code loses numba's reference-count pruning and runs ten times slower.
@njit(cache=True, inline="always")
def sample_successor(T: ProductTables, s: int, a: int, u: float) -> int:
    """The ``k``-th successor of ``(s, a)`` where ``u`` falls into its interval."""
    k = 0
    while T.cum[s, a, k] <= u:
        k += 1
    return T.nxt[s, a, k]


@njit(cache=True)
def start_run(T: ProductTables, s: int, tphi: np.ndarray, r: int) -> int:
    """Start run ``r``'s episode in ``s``: the E-LDGBA state, with ``T_Phi`` reset."""
    e = T.start_e[s]
    if T.shaping:
        for j in range(tphi.shape[1]):
            tphi[r, j] = T.shaping_initial[j]
        tphi[r, e] = False
    return e


@njit(cache=True, inline="always")
def step_run(T: ProductTables, s: int, e: int, a: int, u: float):
    """One product step of one run (Definition 4, Eq. 11-12), without shaping.

    Args:
        T: The tables.
        s, e: Environment and E-LDGBA state.
        a: Product action (``>= A`` for ε-actions). An environment action must be
            available in ``s``; callers turn unavailable ones into no-ops (keeping
            this function branch-light keeps it fast, see the note above).
        u: Uniform for the environment transition (unused by ε-moves).

    Returns:
        ``(s', e', reward, discount, accepting, round_completed, is_eps, valid)``;
        ``valid`` is False only for an unavailable ε-action (then nothing moves).

    """
    n_env = T.available.shape[1]
    s1 = s
    e1 = np.int64(e)
    reward = 0.0
    discount = T.gamma_F
    accepting = False
    completed = False
    valid = True
    is_eps = a >= n_env
    if is_eps:  # an ε-move changes q only (Definition 4, case 2)
        t = T.eps_next[e, a - n_env]
        valid = t >= 0
        if valid:
            e1 = np.int64(t)
    else:  # an env action: s' ~ p_S(s, a, .), q' = delta(q, L(s'))
        s1 = sample_successor(T, s, a, u)
        letter = T.letters[s1]
        e1 = np.int64(T.next[e, letter])
        reward = T.reward[e, letter]
        discount = T.discount[e, letter]
        accepting = T.accepting[e, letter]
        completed = T.round_[e, letter]
    return s1, e1, reward, discount, accepting, completed, is_eps, valid


@njit(cache=True, inline="always")
def shaping_step(T: ProductTables, tphi: np.ndarray, r: int, accepting: bool, completed: bool, e1: int) -> float:
    """Eq. 13-15 after an environment step of run ``r`` into ``e1``: the bonus, and
    the update of the run's shaping frontier ``tphi[r]`` (docs/paper.md R4).
    """
    bonus = T.bonus if (not accepting and tphi[r, e1]) else 0.0
    if completed:
        for j in range(tphi.shape[1]):
            tphi[r, j] = T.shaping_initial[j]
    elif not accepting:
        tphi[r, e1] = False
    return bonus


@njit(cache=True)
def step_batch(T, s, e, actions, u, tphi, out_f, out_b):
    """``step_run`` for every run; ``s`` and ``e`` are updated in place.

    ``out_f[:, 0:2]`` receive reward and discount, ``out_b[:, 0:4]`` the flags
    accepting, round completed, ε and valid.
    """
    n_env = T.available.shape[1]
    for r in range(s.shape[0]):
        a = actions[r]
        if a < n_env and not T.available[s[r], a]:  # an unavailable action is a no-op
            s1, e1, rew, disc, acc, rnd, is_eps, valid = s[r], e[r], 0.0, T.gamma_F, False, False, False, False
        else:
            s1, e1, rew, disc, acc, rnd, is_eps, valid = step_run(T, s[r], e[r], a, u[r])
            if T.shaping and not is_eps:
                rew += shaping_step(T, tphi, r, acc, rnd, e1)
        s[r] = s1
        e[r] = e1
        out_f[r, 0] = rew
        out_f[r, 1] = disc
        out_b[r, 0] = acc
        out_b[r, 1] = rnd
        out_b[r, 2] = is_eps
        out_b[r, 3] = valid
