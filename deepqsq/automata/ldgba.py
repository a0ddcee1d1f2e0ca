"""The limit-deterministic generalized Büchi automaton (LDGBA) of Definition 1, as tables.

An :class:`LDGBA` is immutable and holds plain numpy arrays, so that a product step is
a handful of array lookups. Letters are integers: bit ``i`` of a letter is set iff the
atomic proposition ``aps[i]`` holds (see :meth:`LDGBA.letter`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class LDGBA:
    """An LDGBA ``A = (Q, Sigma, delta, q0, F)`` with the partition ``Q = Q_N ∪ Q_D``.

    Attributes:
        formula: The LTL formula it was translated from (Spot's spelling).
        aps: Atomic propositions in letter-bit order (sorted by name).
        delta: int32 ``(n_states, 2**len(aps))``: the successor of every state for every
            letter. Total: a missing Spot edge leads to a rejecting sink.
        eps: int32 ``(n_states, n_eps)``: the ε-successor of a state for each ε-action
            (one per limit-deterministic component), -1 where there is none. Only
            states of ``Q_N`` have ε-successors, and they lie in ``Q_D``.
        deterministic: bool ``(n_states,)``: membership of ``Q_D``.
        accepting_sets: bool ``(n_sets, n_states)``: row ``j`` is ``F_{j+1}``, a subset
            of ``Q_D``. There is always at least one set.
        sink: bool ``(n_states,)``: non-accepting sinks (Definition 3): no accepting
            run starts there. Every sink is absorbing.
        violation: bool ``(n_states,)``: the sinks entered by violating the safety part
            ``G phi_safe`` of a task ``phi_g & G phi_safe`` (a subset of ``sink``).
        initial: The initial state ``q0``.
        state_names: A readable name per state (``N:3`` for a state of ``Q_N`` copied
            from Spot's state 3, ``D1:3{0}`` for its twin in component 1 entered with
            mark 0, ``reject``, ``violation``).
        safety_formula: The safety part ``G phi_safe`` found in the formula, or None.
        unsafe_aps: Propositions that alone violate the safety part when it is
            propositional (e.g. ``c`` for ``G !c``); the default unsafe labels.

    """

    formula: str
    aps: tuple[str, ...]
    delta: np.ndarray
    eps: np.ndarray
    deterministic: np.ndarray
    accepting_sets: np.ndarray
    sink: np.ndarray
    violation: np.ndarray
    initial: int
    state_names: tuple[str, ...]
    safety_formula: str | None = None
    unsafe_aps: tuple[str, ...] = ()
    _ap_index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._ap_index.update({p: i for i, p in enumerate(self.aps)})
        for name in ("delta", "eps", "deterministic", "accepting_sets", "sink", "violation"):
            getattr(self, name).setflags(write=False)

    @property
    def n_states(self) -> int:
        """``|Q|``."""
        return int(self.delta.shape[0])

    @property
    def n_letters(self) -> int:
        """``|Sigma| = 2**|AP|``."""
        return int(self.delta.shape[1])

    @property
    def n_sets(self) -> int:
        """``f``, the number of accepting sets."""
        return int(self.accepting_sets.shape[0])

    @property
    def n_eps(self) -> int:
        """Number of ε-actions."""
        return int(self.eps.shape[1])

    @property
    def nondeterministic(self) -> np.ndarray:
        """bool ``(n_states,)``: membership of ``Q_N``."""
        return ~self.deterministic

    def letter(self, labels: Iterable[str]) -> int:
        """The letter of a set of labels; labels that are not propositions are ignored."""
        index = self._ap_index
        letter = 0
        for p in labels:
            i = index.get(p)
            if i is not None:
                letter |= 1 << i
        return letter

    def letter_labels(self, letter: int) -> tuple[str, ...]:
        """The propositions that hold in ``letter``."""
        return tuple(p for i, p in enumerate(self.aps) if (letter >> i) & 1)

    def set_words(self, q: int) -> tuple[str, ...]:
        """A name per accepting set as seen from state ``q``, for plots and summaries.

        ``F_{j+1}`` is named by the propositions that hold on *every* letter that
        enters it from a state reachable from ``q`` (e.g. ``goal1``, or ``a`` for the
        ``FG a`` component of ``FG a | FG b``), joined by ``&``; ``F{j+1}`` where no
        proposition is common to those letters (or none enters it).
        """
        reach = np.zeros(self.n_states, dtype=np.bool_)
        reach[q] = True
        frontier = [q]
        while frontier:
            nxt = np.unique(self.delta[frontier].ravel())
            new = nxt[~reach[nxt]]
            reach[new] = True
            frontier = list(new)
        names = []
        for j in range(self.n_sets):
            enter = self.accepting_sets[j][self.delta[reach & ~self.sink]]  # (n_reach, n_letters)
            letters = np.flatnonzero(enter.any(axis=0))
            common = np.bitwise_and.reduce(letters) if len(letters) else 0
            props = self.letter_labels(int(common))
            names.append(" & ".join(props) if props else f"F{j + 1}")
        return tuple(names)

    def set_mask(self) -> np.ndarray:
        """int64 ``(n_states,)``: bit ``j`` set iff the state is in ``F_{j+1}``."""
        weights = (1 << np.arange(self.n_sets, dtype=np.int64))[:, None]
        return (self.accepting_sets.astype(np.int64) * weights).sum(axis=0)

    def run(self, word: Iterable[Iterable[str]]) -> list[int]:
        """The states visited while reading a finite word without taking ε-moves."""
        q = self.initial
        states = [q]
        for labels in word:
            q = int(self.delta[q, self.letter(labels)])
            states.append(q)
        return states

    def summary(self) -> dict[str, object]:
        """Sizes, partition and accepting sets, as plain Python values."""
        return {
            "formula": self.formula,
            "aps": list(self.aps),
            "states": self.n_states,
            "initial": self.state_names[self.initial],
            "Q_N": [self.state_names[q] for q in np.flatnonzero(~self.deterministic)],
            "Q_D": [self.state_names[q] for q in np.flatnonzero(self.deterministic)],
            "accepting_sets": [[self.state_names[q] for q in np.flatnonzero(row)] for row in self.accepting_sets],
            "eps_actions": self.n_eps,
            "eps_moves": int((self.eps >= 0).sum()),
            "sinks": [self.state_names[q] for q in np.flatnonzero(self.sink)],
            "violation_sinks": [self.state_names[q] for q in np.flatnonzero(self.violation)],
            "safety_formula": self.safety_formula,
            "unsafe_aps": list(self.unsafe_aps),
        }
