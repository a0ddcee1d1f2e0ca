"""Compiled product steps (numba): one run's step of Definition 4 as plain code.

These functions are the single implementation of a product step on an exact model:
:class:`~deepqsq.product.batched.BatchedProduct` calls them for a batch, and the
tabular training kernel calls them inside its loop. They read only the tables of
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
    )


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
        tphi[r, :] = T.shaping_initial
        tphi[r, e] = False
    return e


@njit(cache=True, inline="always")
def step_run(T: ProductTables, s: int, e: int, a: int, u: float, tphi: np.ndarray, r: int):
    """One product step of one run (Definition 4, Eq. 11-15).

    Args:
        T: The tables.
        s, e: Environment and E-LDGBA state.
        a: Product action (``>= A`` for ε-actions).
        u: Uniform for the environment transition (unused by ε-moves).
        tphi: bool ``(R, E)``: the shaping frontiers, row ``r`` updated in place.
        r: The run.

    Returns:
        ``(s', e', reward, discount, accepting, round_completed, is_eps, valid)``.

    """
    n_env = T.available.shape[1]
    if a >= n_env:
        t = T.eps_next[e, a - n_env]
        if t >= 0:
            return s, t, 0.0, T.gamma_F, False, False, True, True
        return s, e, 0.0, T.gamma_F, False, False, True, False
    valid = T.available[s, a]
    s1 = sample_successor(T, s, a, u) if valid else s
    letter = T.letters[s1]
    e1 = T.next[e, letter]
    acc = T.accepting[e, letter]
    rnd = T.round_[e, letter]
    reward = T.reward[e, letter]
    if T.shaping:
        if not acc and tphi[r, e1]:
            reward += T.bonus
        if rnd:
            tphi[r, :] = T.shaping_initial
        elif not acc:
            tphi[r, e1] = False
    return s1, e1, reward, T.discount[e, letter], acc, rnd, False, valid


@njit(cache=True)
def step_batch(T, s, e, actions, u, tphi, out_f, out_b):
    """``step_run`` for every run; ``s`` and ``e`` are updated in place.

    ``out_f[:, 0:2]`` receive reward and discount, ``out_b[:, 0:4]`` the flags
    accepting, round completed, ε and valid.
    """
    for r in range(s.shape[0]):
        s1, e1, rew, disc, acc, rnd, is_eps, valid = step_run(T, s[r], e[r], actions[r], u[r], tphi, r)
        s[r] = s1
        e[r] = e1
        out_f[r, 0] = rew
        out_f[r, 1] = disc
        out_b[r, 0] = acc
        out_b[r, 1] = rnd
        out_b[r, 2] = is_eps
        out_b[r, 3] = valid
