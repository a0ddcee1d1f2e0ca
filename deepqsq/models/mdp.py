"""Exact finite MDP models ``M = (S, A, p_S, s_0, Pi, L)`` as arrays.

One :class:`ExplicitMDP` describes every environment with an exact model: the grid
worlds, explicit-MDP JSON files and PRISM models. The same arrays drive exact
evaluation (Pmax, policy satisfaction) and sampling in the environments, so the
simulated transition law is the model's by construction.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from deepqsq.errors import ModelError

PROB_TOLERANCE = 1e-9
"""Per (state, action) the probabilities must sum to 1 within this tolerance."""


@dataclass(frozen=True, eq=False)
class ExplicitMDP:
    """A finite MDP with labelled states.

    Transitions are stored as parallel arrays sorted by ``(src, action, dst)``; an
    action is available in a state iff it has transitions there.

    Attributes:
        actions: Action names; action ``i`` is ``actions[i]``.
        labels: Per state, the set of atomic propositions that hold there, ``L(s)``.
        initial: float64 ``(n_states,)``: the initial distribution (one-hot for a
            fixed start ``s_0``).
        src, act, dst: int64 arrays, one entry per transition.
        prob: float64 array, ``p_S(src, act, dst)``.
        state_names: Optional readable names, e.g. ``(row, col)`` for grids (a tuple,
            or a sequence that makes them on access, for large PRISM models).
        declared: The propositions the model's file declares (every PRISM ``label``; an
            explicit-MDP file's labels and ``propositions``), a superset of those that
            label some state; None where nothing is declared (grids, gym envs). A formula
            over a proposition outside a declared set is a typo, not a question.

    """

    actions: tuple[str, ...]
    labels: tuple[frozenset[str], ...]
    initial: np.ndarray
    src: np.ndarray
    act: np.ndarray
    dst: np.ndarray
    prob: np.ndarray
    state_names: Sequence[str] | None = None
    declared: frozenset[str] | None = None

    @classmethod
    def from_transitions(
        cls,
        actions: Sequence[str],
        transitions: Iterable[tuple[int, int, int, float]],
        labels: Sequence[Iterable[str]] | dict[int, Iterable[str]],
        initial: int | Sequence[float] | np.ndarray,
        n_states: int | None = None,
        state_names: Sequence[str] | None = None,
        declared: Iterable[str] | None = None,
    ) -> ExplicitMDP:
        """Build and validate a model.

        Args:
            actions: Action names.
            transitions: ``(state, action, next_state, probability)`` entries.
                Entries repeating a ``(state, action, next_state)`` are summed.
            labels: Per state (sequence) or for some states (dict) the propositions.
            initial: A start state index or a distribution over states.
            n_states: Number of states; inferred from the indices when omitted.
            state_names: Optional names.
            declared: The propositions the model declares (None: not declared); every
                proposition of ``labels`` must be among them.

        Raises:
            ModelError: On out-of-range indices, probabilities outside ``[0, 1]``,
                distributions not summing to 1, a state without actions, or a label
                that is not declared.

        """
        rows = np.array(list(transitions), dtype=np.float64).reshape(-1, 4)
        src = rows[:, 0]
        act = rows[:, 1]
        dst = rows[:, 2]
        prob = rows[:, 3]
        for name, col in (("state", src), ("action", act), ("next state", dst)):
            if not np.all(col == np.floor(col)):
                bad = int(np.flatnonzero(col != np.floor(col))[0])
                raise ModelError(f"transitions[{bad}]: {name} {col[bad]!r} is not an integer")
        src, act, dst = src.astype(np.int64), act.astype(np.int64), dst.astype(np.int64)
        if isinstance(labels, dict):
            label_keys = list(labels)
        else:
            label_keys = list(range(len(labels)))
        if n_states is None:
            candidates = [int(src.max()) + 1 if len(src) else 0, int(dst.max()) + 1 if len(dst) else 0]
            candidates += [max(label_keys) + 1 if label_keys else 0]
            if isinstance(initial, (int, np.integer)):
                candidates.append(int(initial) + 1)
            else:
                candidates.append(len(initial))
            n_states = max(candidates)
        if n_states <= 0:
            raise ModelError("model has no states")
        return cls.from_arrays(actions, src, act, dst, prob, labels, initial, n_states, state_names, declared)

    @classmethod
    def from_arrays(
        cls,
        actions: Sequence[str],
        src: np.ndarray,
        act: np.ndarray,
        dst: np.ndarray,
        prob: np.ndarray,
        labels: Sequence[Iterable[str]] | dict[int, Iterable[str]],
        initial: int | Sequence[float] | np.ndarray,
        n_states: int,
        state_names: Sequence[str] | None = None,
        declared: Iterable[str] | None = None,
        *,
        copy: bool = True,
    ) -> ExplicitMDP:
        """Build and validate a model from transition arrays (see :meth:`from_transitions`).

        Arrays already sorted by ``(src, act, dst)`` without repeats (as PRISM models
        arrive) skip the sort. With ``copy=False`` such arrays become the model's own
        (made read-only, not copied): the caller hands them over and must not keep them.
        """
        actions = tuple(str(a) for a in actions)
        n_actions = len(actions)
        if n_actions == 0:
            raise ModelError("model has no actions")
        src = np.asarray(src, dtype=np.int64)
        act = np.asarray(act, dtype=np.int64)
        dst = np.asarray(dst, dtype=np.int64)
        prob = np.asarray(prob, dtype=np.float64)
        for name, col, hi in (("state", src, n_states), ("action", act, n_actions), ("next state", dst, n_states)):
            bad = np.flatnonzero((col < 0) | (col >= hi))
            if len(bad):
                i = int(bad[0])
                raise ModelError(f"transitions[{i}]: {name} {int(col[i])} is out of range [0, {hi - 1}]")
        bad = np.flatnonzero(~np.isfinite(prob) | (prob < 0) | (prob > 1))
        if len(bad):
            i = int(bad[0])
            raise ModelError(f"transitions[{i}]: probability {prob[i]!r} is not in [0, 1]")
        keep = prob > 0
        if not keep.all():
            src, act, dst, prob = src[keep], act[keep], dst[keep], prob[keep]
        # Sort and merge duplicates (nothing to do when strictly increasing already).
        key = (src * n_actions + act) * n_states + dst
        if len(key) > 1 and not bool(np.all(key[1:] > key[:-1])):
            order = np.argsort(key, kind="stable")
            key, src, act, dst, prob = key[order], src[order], act[order], dst[order], prob[order]
            start = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
            if len(start) != len(key):
                prob = np.add.reduceat(prob, start)
                src, act, dst = src[start], act[start], dst[start]
        elif copy:  # a private copy, frozen below, whatever the caller holds
            src, act, dst, prob = src.copy(), act.copy(), dst.copy(), prob.copy()
        sa = src * n_actions + act
        sa_start = np.flatnonzero(np.concatenate([[True], sa[1:] != sa[:-1]])) if len(sa) else np.zeros(0, np.int64)
        totals = np.add.reduceat(prob, sa_start) if len(prob) else np.zeros(0)
        bad = np.flatnonzero(np.abs(totals - 1.0) > PROB_TOLERANCE)
        if len(bad):
            i = int(bad[0])
            s, a = divmod(int(sa[sa_start[i]]), n_actions)
            raise ModelError(f"state {s} action {a} ({actions[a]}): probabilities sum to {totals[i]:.12g}, not 1")
        has_action = np.zeros(n_states, dtype=bool)
        has_action[src] = True
        if not has_action.all():
            s = int(np.flatnonzero(~has_action)[0])
            raise ModelError(f"state {s} has no action (every state needs at least one)")
        label_sets = cls._labels(labels, n_states)
        init = cls._initial(initial, n_states)
        names = None
        if state_names is not None:
            # Lists and tuples are copied; another sequence (names made on access) is kept.
            names = tuple(str(x) for x in state_names) if isinstance(state_names, (list, tuple)) else state_names
            if len(names) != n_states:
                raise ModelError(f"state_names has {len(names)} entries for {n_states} states")
        if declared is not None:
            declared = cls._declared(declared, label_sets)
        for arr in (src, act, dst, prob, init):
            arr.setflags(write=False)
        return cls(
            actions=actions,
            labels=label_sets,
            initial=init,
            src=src,
            act=act,
            dst=dst,
            prob=prob,
            state_names=names,
            declared=declared,
        )

    @staticmethod
    def _declared(declared: Iterable[str], labels: tuple[frozenset[str], ...]) -> frozenset[str]:
        if isinstance(declared, str):
            raise ModelError("declared propositions: expected a list of names, got a string")
        out = frozenset(declared)
        for p in out:
            if not isinstance(p, str) or not p:
                raise ModelError(f"declared propositions: {p!r} is not a non-empty string")
        used = frozenset().union(*set(labels))
        extra = sorted(used - out)
        if extra:
            raise ModelError(f"labels: proposition {extra[0]!r} is not declared")
        return out

    @staticmethod
    def _labels(labels, n_states: int) -> tuple[frozenset[str], ...]:
        if isinstance(labels, (list, tuple)) and len(labels) == n_states and set(map(type, labels)) <= {frozenset}:
            # Already one frozenset per state (PRISM models, grids): check each distinct set once.
            for props in set(labels):
                for p in props:
                    if not isinstance(p, str) or not p:
                        s = labels.index(props)
                        raise ModelError(f"labels: state {s}: proposition {p!r} is not a non-empty string")
            return tuple(labels)
        out = [frozenset()] * n_states
        items = labels.items() if isinstance(labels, dict) else enumerate(labels)
        for s, props in items:
            if not isinstance(s, (int, np.integer)) or not 0 <= s < n_states:
                raise ModelError(f"labels: state {s!r} is out of range [0, {n_states - 1}]")
            if isinstance(props, str):
                raise ModelError(f"labels: state {s}: expected a list of propositions, got a string")
            props = frozenset(props)
            for p in props:
                if not isinstance(p, str) or not p:
                    raise ModelError(f"labels: state {s}: proposition {p!r} is not a non-empty string")
            out[int(s)] = props
        return tuple(out)

    @staticmethod
    def _initial(initial, n_states: int) -> np.ndarray:
        if isinstance(initial, (int, np.integer)):
            if not 0 <= initial < n_states:
                raise ModelError(f"initial_state {int(initial)} is out of range [0, {n_states - 1}]")
            init = np.zeros(n_states)
            init[int(initial)] = 1.0
            return init
        init = np.asarray(initial, dtype=np.float64)
        if init.shape != (n_states,):
            raise ModelError(f"initial distribution has shape {init.shape}, expected ({n_states},)")
        if (init < 0).any() or abs(init.sum() - 1) > PROB_TOLERANCE:
            raise ModelError("initial distribution must be non-negative and sum to 1")
        return init.copy()

    # ----------------------------------------------------------------- sizes
    @property
    def n_states(self) -> int:
        """``|S|``."""
        return len(self.labels)

    @property
    def n_actions(self) -> int:
        """``|A|``."""
        return len(self.actions)

    @property
    def n_transitions(self) -> int:
        """Number of ``(s, a, s')`` with positive probability."""
        return len(self.prob)

    # --------------------------------------------------------- derived tables
    @cached_property
    def available(self) -> np.ndarray:
        """bool ``(n_states, n_actions)``: ``a ∈ A(s)``."""
        out = np.zeros((self.n_states, self.n_actions), dtype=bool)
        out[self.src, self.act] = True
        out.setflags(write=False)
        return out

    @cached_property
    def start_states(self) -> np.ndarray:
        """States with positive initial probability."""
        return np.flatnonzero(self.initial > 0)

    @cached_property
    def _padded(self) -> tuple[np.ndarray, np.ndarray]:
        """Successors and cumulative probabilities per ``(s, a)``, padded to the
        largest branching ``K``: ``next (S, A, K)`` and ``cum (S, A, K)``. The last
        real entry and the padding hold ``inf`` so sampling can never overrun.
        """
        sa = self.src * self.n_actions + self.act
        counts = np.bincount(sa, minlength=self.n_states * self.n_actions)
        k = max(1, int(counts.max()))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        slot = np.arange(len(sa)) - starts[sa]
        nxt = np.zeros((self.n_states * self.n_actions, k), dtype=np.int64)
        cum = np.full((self.n_states * self.n_actions, k), np.inf)
        nxt[sa, slot] = self.dst
        run = np.cumsum(self.prob)
        before = np.where(starts[sa] > 0, run[np.maximum(starts[sa] - 1, 0)], 0.0)
        cum[sa, slot] = run - before
        # The last real successor takes all remaining mass (no overrun by rounding).
        has = np.flatnonzero(counts > 0)
        cum[has, counts[has] - 1] = np.inf
        nxt = nxt.reshape(self.n_states, self.n_actions, k)
        cum = cum.reshape(self.n_states, self.n_actions, k)
        nxt.setflags(write=False)
        cum.setflags(write=False)
        return nxt, cum

    def sample_next(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Sample successors given uniforms: the transition law of every env.

        Args:
            states: int array of current states.
            actions: int array of actions (available ones).
            u: float array of uniforms in ``[0, 1)``, one per state.

        Returns:
            int64 array of next states: the ``k``-th successor of ``(s, a)`` is taken
            when ``u`` falls into its cumulative-probability interval.

        """
        nxt, cum = self._padded
        c = cum[states, actions]
        k = (c <= np.asarray(u)[..., None]).sum(axis=-1)
        return nxt[states, actions, k]

    def sample_next_one(self, state: int, action: int, u: float) -> int:
        """Scalar :meth:`sample_next`."""
        nxt, cum = self._padded
        c = cum[state, action]
        return int(nxt[state, action, int((c <= u).sum())])

    def sample_start(self, u: np.ndarray | float) -> np.ndarray:
        """Sample start states from the initial distribution given uniforms."""
        cum = np.cumsum(self.initial)
        cum[-1] = np.inf
        return np.searchsorted(cum, np.asarray(u), side="right")

    @cached_property
    def propositions(self) -> frozenset[str]:
        """Every proposition that labels some state (see also :attr:`declared`)."""
        return frozenset().union(*set(self.labels))

    def letters(self, aps: Sequence[str]) -> np.ndarray:
        """int64 ``(n_states,)``: each state's letter over ``aps`` (bit i = aps[i])."""
        index = {p: i for i, p in enumerate(aps)}
        out = np.zeros(self.n_states, dtype=np.int64)
        for s, props in enumerate(self.labels):
            for p in props:
                i = index.get(p)
                if i is not None:
                    out[s] |= 1 << i
        return out

    def label_mask(self, props: Iterable[str]) -> np.ndarray:
        """bool ``(n_states,)``: ``L(s) ∩ props ≠ ∅``."""
        props = frozenset(props)
        return np.array([bool(lab & props) for lab in self.labels], dtype=bool)

    def successors(self, state: int, action: int) -> list[tuple[int, float]]:
        """``[(s', p_S(s, a, s'))]`` for one state-action pair."""
        sel = (self.src == state) & (self.act == action)
        return [(int(d), float(p)) for d, p in zip(self.dst[sel], self.prob[sel], strict=True)]

    def name(self, state: int) -> str:
        """A readable name of a state."""
        return self.state_names[state] if self.state_names is not None else str(state)
