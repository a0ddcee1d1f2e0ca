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
sampling). The value-based selectors of :mod:`deepqsq.explore.selectors` keep their
own compiled interface.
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
