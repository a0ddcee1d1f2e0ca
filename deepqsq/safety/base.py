"""The safety-model contract: what Eq. 25 and the reports read from a safety model.

Two implementations: :class:`deepqsq.safety.tabular.TabularSafety` (MLE counts,
Eq. 17-21) and :class:`deepqsq.deep.safety.LearnedSafety` (a transition-probability
network, Eq. 22-23).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class SafetyTables(NamedTuple):
    """A run's safety values on every state of an exact model.

    Attributes:
        us: float ``(S,)``: ``u_s(s)``, the safety value of staying in ``s`` (what an
            ε-action scores in Eq. 25).
        vs: float ``(S,)``: ``V_s(s) = min_a sum_s' p(s, a, s') u_s(s')`` (Eq. 19).
        qs: float ``(S, A)``: ``Q_s(s, a)`` as Eq. 25 uses it.

    """

    us: np.ndarray
    vs: np.ndarray
    qs: np.ndarray


class SafetyModel(Protocol):
    """The safety values of one run."""

    def tables(self) -> SafetyTables:
        """The values on the model's states as they would be computed now
        (all zero before anything was learned, as Algorithm 1 initialises them);
        computing them never changes the values the agent acts with.
        """
        ...
