"""The Explorer contract: from action values or action probabilities to the action taken.

An explorer turns one row per state of either **action values** (``takes =
"values"``: Q, Eq. 25 scores) or **action probabilities** (``takes =
"probabilities"``: a policy's ``pi(u | x)``) into one chosen action per row, and
says with which probability it drew that action. The probability matters to
on-policy learners: PPO's ratio ``pi_new(u | x) / pi_old(u | x)`` divides by the
probability the action was actually drawn with, so an explorer that draws from
another distribution than the policy (a noisy quantum measurement, say) still
gives the learner the right behaviour probability.

Randomness comes in as uniforms in ``[0, 1)`` drawn by the caller from its own
stream (one row of ``uniforms`` per state), so explorers hold no random state and a
run's checkpoint stays the caller's.

:class:`CategoricalExplorer` draws from the probabilities as they are (PPO's
sampling). :class:`SelectorExplorer` puts any value-based selector of
:mod:`deepqsq.explore.selectors` (ε-greedy, Boltzmann, greedy, the quantum selector's
outcome tables) behind the same contract, with the exact probability of the action it
drew (:func:`selection_probabilities`); the learners' compiled paths call the selectors
directly, with the same uniforms and the same choices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Choice:
    """The actions an explorer chose.

    Attributes:
        actions: int64 ``(n,)``: the chosen action of every row (-1 where no action
            is available).
        prob: float64 ``(n,)``: the probability with which each was drawn (0 where
            no action is available).

    """

    actions: np.ndarray
    prob: np.ndarray


@runtime_checkable
class Explorer(Protocol):
    """Chooses one available action per row (see the module docstring)."""

    takes: Literal["values", "probabilities"]
    """What :meth:`choose` reads: action values or action probabilities."""
    n_uniforms: int
    """Uniforms per row that :meth:`choose` consumes."""

    def choose(self, x: np.ndarray, mask: np.ndarray, uniforms: np.ndarray) -> Choice:
        """One action per row.

        Args:
            x: float ``(n, U)``: action values or probabilities (per :attr:`takes`).
            mask: bool ``(n, U)``: the available actions (the product's U(x)).
            uniforms: float ``(n, n_uniforms)`` in ``[0, 1)``.

        """
        ...


class CategoricalExplorer:
    """Draws ``u`` with probability ``p(u) / sum_{v in U(x)} p(v)`` (inverse CDF on
    one uniform per row): the policy's own distribution restricted to the available
    actions.
    """

    takes: Literal["values", "probabilities"] = "probabilities"
    n_uniforms = 1

    def choose(self, x: np.ndarray, mask: np.ndarray, uniforms: np.ndarray) -> Choice:
        p = np.where(mask, np.asarray(x, dtype=np.float64), 0.0)
        total = p.sum(axis=1)
        cum = np.cumsum(p, axis=1)
        u = np.asarray(uniforms, dtype=np.float64).reshape(len(p), -1)[:, 0] * total
        # the first action whose cumulative mass passes u; masked actions have no mass
        actions = (cum <= u[:, None]).sum(axis=1)
        actions = np.minimum(actions, p.shape[1] - 1)
        # float rounding can land past the last available action: step back to it
        last = p.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)
        actions = np.where(mask[np.arange(len(p)), actions], actions, last)
        none = total <= 0
        prob = np.where(none, 0.0, p[np.arange(len(p)), actions] / np.where(none, 1.0, total))
        return Choice(actions=np.where(none, -1, actions).astype(np.int64), prob=prob)


def selection_probabilities(
    kind: int, param: float, scores: np.ndarray, mask: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """float ``(n, U)``: the probability with which :func:`~deepqsq.explore.selectors.select_one`
    chooses each action, row by row (0 on unavailable actions).

    Args:
        kind, param, table: The selector's primitive, parameter and table.
        scores: float ``(n, U)``; mask: bool ``(n, U)``.

    """
    from deepqsq.explore.selectors import BOLTZMANN, EGREEDY, MARKED_TABLE

    scores = np.asarray(scores, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    masked = np.where(mask, scores, -np.inf)
    best = masked.max(axis=1, keepdims=True)
    ties = mask & (masked == best)
    greedy = ties / np.maximum(ties.sum(axis=1, keepdims=True), 1)
    n_avail = mask.sum(axis=1, keepdims=True)
    if kind == EGREEDY:
        return (1.0 - param) * greedy + param * mask / np.maximum(n_avail, 1)
    if kind == BOLTZMANN and param > 0.0:
        w = np.where(mask, np.exp((masked - best) / param), 0.0)
        return w / w.sum(axis=1, keepdims=True)
    if kind == MARKED_TABLE:
        out = np.zeros_like(scores)
        for i in range(len(scores)):
            avail = np.flatnonzero(mask[i])
            m = len(avail)
            cum = table[m, :m, :m]  # row: the marked index; columns: cumulative over the available actions
            pk = np.diff(np.concatenate([np.zeros((m, 1)), cum[:, : m - 1], np.ones((m, 1))], axis=1), axis=1)
            for j, a in enumerate(avail):
                if ties[i, a]:
                    out[i, avail] += greedy[i, a] * pk[j]
        return out
    return greedy


class SelectorExplorer:
    """A value-based selector (:class:`~deepqsq.explore.selectors.Selector`) at one
    parameter value as an :class:`Explorer`: the action is the selector's own
    (:func:`~deepqsq.explore.selectors.select_batch` on the same uniforms), the
    probability its exact chance (:func:`selection_probabilities`).

    Args:
        selector: The selector (``make_selector(kind, schedule)``).
        parameter: Its parameter (ε, temperature, noise level), e.g. ``selector.parameter(episode)``.
        n_actions: The product's actions (sizes the selector's table).

    """

    takes: Literal["values", "probabilities"] = "values"

    def __init__(self, selector, parameter: float, n_actions: int) -> None:
        self.selector = selector
        self.parameter = float(parameter)
        self.n_uniforms = int(selector.n_uniforms)
        self.table = selector.table(self.parameter, n_actions)

    def choose(self, x: np.ndarray, mask: np.ndarray, uniforms: np.ndarray) -> Choice:
        from deepqsq.explore.selectors import select_batch

        x = np.asarray(x, dtype=np.float64)
        mask = np.asarray(mask, dtype=bool)
        u = np.asarray(uniforms, dtype=np.float64).reshape(len(x), -1)
        actions = select_batch(self.selector.kind, self.parameter, x, mask, u, self.table)
        p = selection_probabilities(self.selector.kind, self.parameter, x, mask, self.table)
        rows = np.arange(len(x))
        none = ~mask.any(axis=1)
        prob = np.where(none, 0.0, p[rows, np.maximum(actions, 0)])
        return Choice(actions=np.where(none, -1, actions).astype(np.int64), prob=prob)
