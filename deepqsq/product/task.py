"""A compiled task: the formula's E-LDGBA with the reward design of Eq. 11-15.

A :class:`Task` is built once and shared by the single product environment, the
batched product and the exact evaluator, so all three agree on every number.

Reward and discount (Eq. 11-12), per product transition ``x -> x'``:

* ``R = 1 - r_F`` and ``gamma = r_F`` when the transition is accepting (it removes an
  accepting set from the frontier, docs/paper.md R3);
* ``R = 0`` and ``gamma = gamma_F`` otherwise, ε-moves included.

Shaping (Eq. 13-15, optional): ``R' = R + gamma * Phi(x') - Phi(x)`` with
``Phi(x) = 1 - r_F`` iff the automaton state of ``x`` is in the shaping frontier
``T_Phi`` of not yet visited, non-accepting automaton states (Eq. 15). We store
E-LDGBA states with the frontier after the update, where "accepting" is a property
of the transition entering a state (docs/paper.md R3); so the paper's
``T_Phi0 = Q̄ minus (Q̄_F, q̄0, Q̄_sink)`` becomes: every live E-LDGBA state except
the initial one, entered by a *non-accepting* transition. Per step, with ``T_Phi``
read before the step (docs/paper.md R4):

* a non-accepting, non-ε transition into ``e' ∈ T_Phi`` earns ``gamma_F * (1 - r_F)``
  and removes ``e'`` from ``T_Phi``;
* ``Phi(x)`` of the state left is always 0 (it left ``T_Phi`` when it was entered,
  or it was entered by an accepting transition and is in ``Q̄_F``);
* accepting transitions earn no bonus and leave ``T_Phi`` alone, except that a
  completed round resets ``T_Phi`` to ``T_Phi0``;
* ε-moves earn nothing and leave ``T_Phi`` alone.

``T_Phi`` is not part of the product state, so the invariance argument of Ng et al.
does not apply as such; the tests check the optimal policy against exact values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from deepqsq.automata.construct import MAX_AUTOMATON_STATES, translate
from deepqsq.automata.eldgba import ELDGBA
from deepqsq.automata.ldgba import LDGBA
from deepqsq.errors import ConfigError

ON_VIOLATION = ("continue", "terminate")
ON_ACCEPT = ("continue", "terminate")


@dataclass(frozen=True, eq=False)
class Task:
    """An LTL task compiled for the product.

    Attributes:
        formula: The LTL formula.
        r_F: Discount on accepting transitions; the reward there is ``1 - r_F``.
        gamma_F: Discount on every other transition.
        shaping: Add the potential-based shaping of Eq. 13-15.
        on_violation: ``"continue"`` (the run goes on after the automaton enters a
            rejecting sink, docs/paper.md R7) or ``"terminate"`` (the episode ends
            there: every sink has value 0).
        on_accept: ``"continue"`` or ``"terminate"``: the episode ends when the
            automaton enters a state where the task is done (:attr:`done`; co-safe
            tasks such as the Reward Machines benchmark's). The step that enters it
            is accepting (it earns ``1 - r_F``) and terminal.
        unsafe: Labels whose states are unsafe (Eq. 17 as docs/paper.md R1 reads it:
            ``L(s) ∩ L_us ≠ ∅``). Default: the propositions that alone violate the
            safety part of the formula (``c`` for ``G !c``).
        ldgba: The LDGBA (built from ``formula`` when not given).
        max_automaton_states: Limit on the states of each automaton built
            (``FormulaError`` past it).
        automaton: The E-LDGBA.

    """

    formula: str
    r_F: float = 0.99
    gamma_F: float = 0.99999
    shaping: bool = False
    on_violation: str = "continue"
    on_accept: str = "continue"
    unsafe: tuple[str, ...] | None = None
    ldgba: LDGBA | None = None
    max_automaton_states: int = MAX_AUTOMATON_STATES
    automaton: ELDGBA = field(init=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.r_F, (int, float)) and 0.0 < self.r_F < 1.0):
            raise ConfigError(f"task.r_F = {self.r_F!r} must lie in (0, 1)")
        if not (isinstance(self.gamma_F, (int, float)) and 0.0 < self.gamma_F <= 1.0):
            raise ConfigError(f"task.gamma_F = {self.gamma_F!r} must lie in (0, 1]")
        if self.on_violation not in ON_VIOLATION:
            raise ConfigError(f"task.on_violation = {self.on_violation!r}; choose one of {', '.join(ON_VIOLATION)}")
        if self.on_accept not in ON_ACCEPT:
            raise ConfigError(f"task.on_accept = {self.on_accept!r}; choose one of {', '.join(ON_ACCEPT)}")
        limit = self.max_automaton_states
        if not (isinstance(limit, int) and limit >= 1):
            raise ConfigError(f"task.max_automaton_states = {limit!r} must be a positive integer")
        ldgba = self.ldgba if self.ldgba is not None else translate(self.formula, limit)
        object.__setattr__(self, "ldgba", ldgba)
        object.__setattr__(self, "automaton", ELDGBA.from_ldgba(ldgba, max_states=limit))
        if isinstance(self.unsafe, str):
            unsafe = (self.unsafe,)
        else:
            unsafe = tuple(ldgba.unsafe_aps) if self.unsafe is None else tuple(self.unsafe)
        object.__setattr__(self, "unsafe", unsafe)
        if self.on_accept == "terminate" and not self.done.any():
            raise ConfigError(
                f"task.on_accept = terminate: the automaton of {self.formula!r} has no state where the task is "
                "done (an accepting state it never leaves); the formula is not co-safe"
            )

    @classmethod
    def make(cls, task: Task | str, **kwargs: Any) -> Task:
        """A task from a formula and keyword arguments, or an existing task as is."""
        if isinstance(task, Task):
            if kwargs:
                raise TypeError("pass task options to Task(...), not next to an existing Task")
            return task
        return cls(formula=task, **kwargs)

    def action_mask(self, env_available: np.ndarray, e: np.ndarray | int) -> np.ndarray:
        """``U(x)`` of Definition 4 at product states ``x = (s, e)``: the actions the
        environment offers at ``s`` (``env_available``, bool ``(..., A)``), then the
        ε-actions the E-LDGBA offers at ``e`` (one per limit-deterministic component).
        The one place the product's action set is computed.

        Returns:
            bool ``(..., A + n_eps)``.

        """
        return np.concatenate([np.asarray(env_available, dtype=bool), self.automaton.eps_available[e]], axis=-1)

    # -------------------------------------------------------------- tables
    @cached_property
    def reward_table(self) -> np.ndarray:
        """float64 ``(n_eldgba, n_letters)``: Eq. 11 per transition (a completing
        transition under ``on_accept: terminate`` counts as accepting, :attr:`completes`).
        """
        return np.where(self.automaton.accepting | self.completes, 1.0 - self.r_F, 0.0)

    @cached_property
    def discount_table(self) -> np.ndarray:
        """float64 ``(n_eldgba, n_letters)``: Eq. 12 per transition."""
        return np.where(self.automaton.accepting | self.completes, self.r_F, self.gamma_F)

    @cached_property
    def completes(self) -> np.ndarray:
        """bool ``(n_eldgba, n_letters)``: under ``on_accept: terminate``, the transition
        enters a state where the task is done from one where it is not. It earns
        ``1 - r_F`` like an accepting one (the automaton may mark acceptance only on a
        later step: Spot's automaton of ``F a`` enters its ``true`` state unmarked and
        marks the loop there) and ends the episode. All False otherwise.
        """
        if self.on_accept != "terminate":
            return np.zeros(self.automaton.next.shape, dtype=bool)
        done = self.done
        return done[self.automaton.next] & ~done[:, None]

    @cached_property
    def shaping_initial(self) -> np.ndarray:
        """``T_Phi0`` (Eq. 14), bool ``(n_eldgba,)``: live E-LDGBA states but the initial one."""
        e = self.automaton
        out = ~e.sink
        out[e.initial] = False
        out.setflags(write=False)
        return out

    def shaping_bonus(self, accepting, in_tphi):
        """Eq. 13 with Eq. 15: ``gamma_F * (1 - r_F)`` for a non-accepting step into
        a state of ``T_Phi`` (scalars or arrays).
        """
        return self.gamma_F * self.potential * (~np.asarray(accepting) & np.asarray(in_tphi))

    def potential_values(self, letters: np.ndarray | None = None) -> np.ndarray:
        """A Markov potential ``Φ(e)`` over E-LDGBA states, float64 ``(n_eldgba,)``:
        ``(1 - r_F) (1 - d(e) / (d_max + 1))``, with ``d(e)`` the fewest automaton
        steps (letters or ε-moves) from ``e`` before an accepting transition is taken
        and ``d_max`` its largest finite value; 0 where none is reachable (the sinks)
        and, under ``on_accept: terminate``, where the task is done.

        Shaping with ``γ Φ(e') - Φ(e)``, γ the transition's own discount (Eq. 12),
        shifts every policy's value by ``-Φ`` of its start, so the optimal policies are
        those without shaping (:mod:`deepqsq.exact.shaping` checks it exactly).

        Args:
            letters: The letters the distance may use, e.g. an environment's
                ``model.letters(aps)`` (default: all): with every letter, a cell
                labelled ``a`` and ``b`` at once makes ``F(a & F b)`` one step long.

        """
        auto = self.automaton
        n = auto.n_states
        use = np.unique(np.asarray(letters)) if letters is not None else np.arange(auto.next.shape[1])
        succ = [set(map(int, auto.next[e, use])) | {int(k) for k in auto.eps_next[e] if k >= 0} for e in range(n)]
        d = np.where(auto.accepting[:, use].any(axis=1), 0, -1)
        level = 0
        while True:  # backward breadth-first search over the automaton graph
            level += 1
            new = [e for e in range(n) if d[e] < 0 and any(d[x] == level - 1 for x in succ[e])]
            if not new:
                break
            d[new] = level
        reach = (d >= 0) & ~auto.sink
        d_max = int(d[reach].max()) if reach.any() else 0
        phi = np.where(reach, self.potential * (1.0 - d / (d_max + 1)), 0.0)
        if self.on_accept == "terminate":
            phi[self.done] = 0.0
        return phi

    @property
    def potential(self) -> float:
        """``Phi`` of a state in ``T_Phi`` (Eq. 15)."""
        return 1.0 - self.r_F

    @property
    def terminate_on_sink(self) -> bool:
        """Whether episodes end when the automaton enters a rejecting sink."""
        return self.on_violation == "terminate"

    @cached_property
    def done(self) -> np.ndarray:
        """bool ``(n_eldgba,)``: the task is done: every continuation is accepted.

        The LDGBA states from which every word leads, within finitely many letters and
        without ε-moves, into a state that is in every accepting set and that every
        letter keeps (the accepting ``true`` loop of a co-safe formula's automaton);
        the least fixpoint of "every letter leads to a done state" from those.
        """
        lg = self.ldgba
        no_eps = (lg.eps < 0).all(axis=1) if lg.eps.size else np.ones(lg.n_states, dtype=bool)
        stays = (lg.delta == np.arange(lg.n_states)[:, None]).all(axis=1)
        done = stays & no_eps & lg.accepting_sets.all(axis=0)
        while True:
            grown = done | (no_eps & done[lg.delta].all(axis=1))
            if (grown == done).all():
                break
            done = grown
        out = done[self.automaton.q]
        out.setflags(write=False)
        return out

    @cached_property
    def terminal(self) -> np.ndarray:
        """bool ``(n_eldgba,)``: entering the state ends the episode (a rejecting sink
        under ``on_violation: terminate``, a done state under ``on_accept: terminate``).
        """
        out = self.automaton.sink & self.terminate_on_sink
        if self.on_accept == "terminate":
            out = out | self.done
        out = np.ascontiguousarray(out, dtype=np.bool_)
        out.setflags(write=False)
        return out

    @cached_property
    def live(self) -> np.ndarray:
        """int64 ``(k,)``: the E-LDGBA states that are neither rejecting sinks nor terminal
        (where counterfactual relabelling starts).
        """
        out = np.flatnonzero(~self.automaton.sink & ~self.terminal)
        out.setflags(write=False)
        return out

    def check_propositions(self, produced: Sequence[str] | frozenset[str]) -> list[str]:
        """Formula propositions (and unsafe labels) that the environment never produces."""
        produced = frozenset(produced)
        return sorted((set(self.ldgba.aps) | set(self.unsafe)) - produced)
