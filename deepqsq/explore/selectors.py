"""Action selectors (Eq. 25 and alternatives) behind one small interface.

A selector turns per-action scores (``Q + beta * Q_s``) and an availability mask
into an action, given a few uniforms from the run's own stream. Each selector is a
small Python object (:class:`Selector`: a ``kind`` code and a per-episode parameter)
and one compiled function, :func:`select_one`, dispatching on the code, so the
tabular training kernel and the batched deep learner share the same code.

Ties are broken uniformly at random (docs/paper.md R8): ``np.argmax`` would pick the
first action and bias early learning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit

from deepqsq.explore.schedules import Schedule

GREEDY, EGREEDY, BOLTZMANN, MARKED_TABLE = 0, 1, 2, 3
QUANTUM = MARKED_TABLE
"""Algorithm 2 samples through the marked-table primitive."""

NO_TABLE = np.zeros((1, 1, 1))
"""The selector table of selectors that need none (see :meth:`Selector.table`)."""


class Selector(Protocol):
    """What the trainer needs from an action selector."""

    kind: int
    """The sampling primitive :func:`select_one` runs (module docstring)."""

    n_uniforms: int
    """Uniforms one selection consumes (1, or 2 for the quantum selector)."""

    def parameter(self, episode: int) -> float:
        """The selector's parameter (ε, temperature, noise level) for an episode counted from 1."""
        ...

    def table(self, parameter: float, n_actions: int) -> np.ndarray:
        """float ``(U + 1, U, U)`` data for :func:`select_one` (``NO_TABLE`` if none)."""
        ...


@dataclass(frozen=True)
class Greedy:
    """Always the best action (ties at random); for evaluation (the schedule is unused)."""

    schedule: Schedule | None = None
    kind: int = GREEDY
    n_uniforms: int = 1

    def parameter(self, episode: int) -> float:
        return 0.0

    def table(self, parameter: float, n_actions: int) -> np.ndarray:
        return NO_TABLE


@dataclass(frozen=True)
class EpsilonGreedy:
    """Eq. 25: with probability ε a uniformly random available action, else the best."""

    schedule: Schedule
    kind: int = EGREEDY
    n_uniforms: int = 1

    def parameter(self, episode: int) -> float:
        return min(1.0, self.schedule(episode))

    def table(self, parameter: float, n_actions: int) -> np.ndarray:
        return NO_TABLE


@dataclass(frozen=True)
class Boltzmann:
    """Softmax over available actions of ``score / T``; ``T`` from the schedule."""

    schedule: Schedule
    kind: int = BOLTZMANN
    n_uniforms: int = 1

    def parameter(self, episode: int) -> float:
        return self.schedule(episode)

    def table(self, parameter: float, n_actions: int) -> np.ndarray:
        return NO_TABLE


@njit(cache=True, inline="always")
def argmax_random(scores: np.ndarray, mask: np.ndarray, u: float) -> int:
    """An action of maximal score among available ones, ties broken by ``u``."""
    best = -np.inf
    ties = 0
    for a in range(scores.shape[0]):
        if mask[a]:
            if scores[a] > best:
                best = scores[a]
                ties = 1
            elif scores[a] == best:
                ties += 1
    pick = min(int(u * ties), ties - 1)
    out = -1
    for a in range(scores.shape[0]):
        if mask[a] and scores[a] == best:
            if pick == 0:
                out = a
                break
            pick -= 1
    return out


@njit(cache=True, inline="always")
def uniform_available(mask: np.ndarray, u: float) -> int:
    """A uniformly random available action."""
    n = 0
    for a in range(mask.shape[0]):
        if mask[a]:
            n += 1
    pick = min(int(u * n), n - 1)
    out = -1
    for a in range(mask.shape[0]):
        if mask[a]:
            if pick == 0:
                out = a
                break
            pick -= 1
    return out


@njit(cache=True, inline="always")
def softmax_sample(scores: np.ndarray, mask: np.ndarray, temperature: float, u: float) -> int:
    """An available action with probability proportional to ``exp(score / T)``."""
    best = -np.inf
    for a in range(scores.shape[0]):
        if mask[a] and scores[a] > best:
            best = scores[a]
    total = 0.0
    for a in range(scores.shape[0]):
        if mask[a]:
            total += math.exp((scores[a] - best) / temperature)
    target = u * total
    acc = 0.0
    out = -1
    for a in range(scores.shape[0]):
        if mask[a]:
            acc += math.exp((scores[a] - best) / temperature)
            out = a
            if acc > target:
                break
    return out


@njit(cache=True, inline="always")
def marked_table_sample(scores: np.ndarray, mask: np.ndarray, table: np.ndarray, u: float, u2: float) -> int:
    """Mark the best available action (ties by ``u``), then draw the action from
    ``table[M, marked]`` (cumulative, over the ``M`` available actions in increasing
    order) with ``u2``; Algorithm 2 from its outcome table.
    """
    best = argmax_random(scores, mask, u)
    n_avail = 0
    marked = 0
    for a in range(mask.shape[0]):
        if mask[a]:
            if a == best:
                marked = n_avail
            n_avail += 1
    k = 0
    while k < n_avail - 1 and table[n_avail, marked, k] <= u2:
        k += 1
    out = -1
    for a in range(mask.shape[0]):
        if mask[a]:
            if k == 0:
                out = a
                break
            k -= 1
    return out


@njit(cache=True, inline="always")
def select_one(
    kind: int, param: float, scores: np.ndarray, mask: np.ndarray, u: float, u2: float, table: np.ndarray
) -> int:
    """One selection.

    ε-greedy reads ``u < ε`` as the explore coin and rescales ``u`` within the branch
    taken (``u / ε`` picks the random action, ``(u - ε) / (1 - ε)`` breaks ties): given
    the branch, the rescaled number is again uniform, so one draw does the work of three.

    Args:
        kind: ``GREEDY``, ``EGREEDY``, ``BOLTZMANN`` or ``MARKED_TABLE``.
        param: ε, the temperature, or the noise level (informative only: the quantum
            selector's distribution is in ``table``).
        scores: float ``(U,)``: ``Q + beta * Q_s``.
        mask: bool ``(U,)``: available actions.
        u: A uniform in ``[0, 1)``.
        u2: A second uniform (used by the quantum selector only).
        table: The selector's table (:meth:`Selector.table`).

    """
    if kind == EGREEDY and u < param:
        a = uniform_available(mask, u / param)
    elif kind == EGREEDY:
        a = argmax_random(scores, mask, (u - param) / (1.0 - param))
    elif kind == BOLTZMANN and param > 0.0:
        a = softmax_sample(scores, mask, param, u)
    elif kind == MARKED_TABLE:
        a = marked_table_sample(scores, mask, table, u, u2)
    else:
        a = argmax_random(scores, mask, u)
    return a


@njit(cache=True)
def select_batch(
    kind: int, param: float, scores: np.ndarray, mask: np.ndarray, u: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """:func:`select_one` for every row of ``scores`` ``(n, U)``; ``u`` is ``(n, k)``
    with ``k >= 1`` uniforms per row (the second one for the quantum selector).
    """
    return select_rows(kind, np.full(scores.shape[0], param), scores, mask, u, table)


@njit(cache=True)
def select_rows(
    kind: int, params: np.ndarray, scores: np.ndarray, mask: np.ndarray, u: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """:func:`select_batch` with a parameter per row, ``params`` ``(n,)`` (the per-copy ε of
    ``explore.copy_spread``).
    """
    out = np.empty(scores.shape[0], dtype=np.int64)
    for i in range(scores.shape[0]):
        u2 = u[i, 1] if u.shape[1] > 1 else 0.0
        out[i] = select_one(kind, params[i], scores[i], mask[i], u[i, 0], u2, table)
    return out
