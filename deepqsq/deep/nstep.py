"""n-step returns (``dqn.n_step``): transitions that reach ``n`` environment moves ahead.

With ``n = 1`` every move is stored as it happens (:mod:`deepqsq.deep.collect`). With
``n > 1`` each copy's moves wait in a queue of the last ``n`` vector steps, and the move
taken at step ``t`` in product state ``(s_t, e)`` is stored once the ``n - 1`` moves
after it are known, as one transition

    (s_t, e) --a_t--> (s_{t+k}, e_k),   R = sum_{j<k} (prod_{i<j} gamma_i) R'_j,
    discount = prod_{j<k} gamma_j,

where ``e_{j+1} = delta(e_j, L(s_{t+j+1}))`` runs the automaton along the copy's own
letters from ``e_0 = e``, ``R'_j`` and ``gamma_j`` are Eq. 11-12's reward and discount of
that automaton step, and ``k <= n`` stops early where the copy's episode ended
(terminated, truncated or cut by ``train.max_episode_steps``), where the automaton
reaches a terminal state (then the transition is terminal), or before a step that was
not an environment move (an ε-move or a copy that waited). The Double DQN target is
unchanged (:func:`deepqsq.deep.dqn.double_dqn_targets`): ``R`` plus ``discount`` times
the bootstrapped value of the state reached.

With ``agent.counterfactual`` the same is done for every other live automaton state
``e``: the chain starts there and follows the same letters (counterfactual relabelling
of the whole segment, :mod:`deepqsq.deep.relabel`). ε-moves and waits stay one-step
transitions.

The returns are not corrected for the policy along the segment (as in Rainbow's
multi-step targets). For the real chain the moves after the first are the behaviour
policy's, a bias that shrinks with ε. For a relabelled chain they are the moves the
copy chose for its *real* automaton state, not the greedy ones for ``e``: that bias
does not shrink with ε, and since the rewards are not negative it mostly pulls the
relabelled values down. Both are the reason ``n`` stays small (the Water config uses 3).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from deepqsq.deep.bound import ReturnBound
from deepqsq.deep.replay import ReplayBuffer
from deepqsq.product.vector import VectorProduct


class NStepQueue:
    """The last ``n`` vector steps of one run, emitted as n-step transitions.

    Args:
        n: Environment moves per transition (at least 2).
        live_e: int ``(k,)``: the non-sink, non-terminal E-LDGBA states (the chains of
            counterfactual relabelling).
        counterfactual: Also emit the chains of the other live states.
        bound: With ``dqn.return_bound``, the run's :class:`~deepqsq.deep.bound.ReturnBound`
            (each stored chain is noted there with the move it starts with).

    """

    def __init__(self, n: int, live_e: np.ndarray, counterfactual: bool, bound: ReturnBound | None = None) -> None:
        self.n = int(n)
        self.bound = bound
        self.live_e = np.asarray(live_e, dtype=np.int64)
        self.counterfactual = bool(counterfactual)
        self.steps: deque[dict[str, np.ndarray]] = deque()
        self.pending: dict[str, np.ndarray] | None = None

    def record(self, product: VectorProduct, features: np.ndarray, e: np.ndarray, actions, moved, stop) -> None:
        """Hold the vector step just taken (product *after* the step); :meth:`commit` queues it.

        The held step is a dict of per-copy arrays: ``moved``, ``features`` and ``e``
        (before), ``action``, ``letter``, ``next_features`` and ``next_available`` (after),
        ``stop`` (the episode ended there) and, with a bound, ``tags`` (``(2, n_envs)``:
        each copy's episode and the move's position in it, :meth:`ReturnBound.tags`).

        Args:
            product: The run's product.
            features: float32 ``(n_envs, d)``: the environment features before the step.
            e: int ``(n_envs,)``: the E-LDGBA states before the step.
            actions: int ``(n_envs,)``: the actions taken.
            moved: bool ``(n_envs,)``: the copy's environment moved.
            stop: bool ``(n_envs,)``: the copy's episode ended with this step (so far).

        """
        env = product.env
        self.pending = {
            "moved": np.asarray(moved, dtype=bool).copy(),
            "features": features,
            "e": np.asarray(e, dtype=np.int64).copy(),
            "action": np.asarray(actions, dtype=np.int64).copy(),
            "letter": env.letters().copy(),
            "next_features": env.features().copy(),
            "next_available": env.available().copy(),
            "stop": np.asarray(stop, dtype=bool).copy(),
        }
        if self.bound is not None:
            self.pending["tags"] = self.bound.tags(np.arange(env.n))

    def mark_stop(self, rows: np.ndarray) -> None:
        """The episodes of ``rows`` ended with the pending step (cut by the step limit)."""
        self.pending["stop"][rows] = True

    def commit(self, buffer: ReplayBuffer, product: VectorProduct) -> None:
        """Queue the pending step; once ``n`` steps wait, store the oldest one's moves."""
        if self.pending is None:
            return
        self.steps.append(self.pending)
        self.pending = None
        if len(self.steps) == self.n:
            self._emit(buffer, product)
            self.steps.popleft()

    def flush(self, buffer: ReplayBuffer, product: VectorProduct) -> None:
        """Store every queued move with the steps there are (all copies restart)."""
        if self.pending is not None:
            self.commit(buffer, product)
        while self.steps:
            self._emit(buffer, product)
            self.steps.popleft()

    def _emit(self, buffer: ReplayBuffer, product: VectorProduct) -> None:
        """Store the moves of the oldest queued step, one chain per automaton state."""
        task, auto = product.task, product.auto
        first = self.steps[0]
        moved = np.flatnonzero(first["moved"])
        if not len(moved):
            return
        e_real = first["e"][moved]
        if self.counterfactual:
            r = np.repeat(moved, len(self.live_e))
            e = np.tile(self.live_e, len(moved))
            keep = e != np.repeat(e_real, len(self.live_e))
            r, e = np.concatenate([moved, r[keep]]), np.concatenate([e_real, e[keep]])
        else:
            r, e = moved, e_real
        start = e
        ret = np.zeros(len(r))
        disc = np.ones(len(r))
        last = np.zeros(len(r), dtype=np.int64)
        terminal = np.zeros(len(r), dtype=bool)
        alive = np.ones(len(r), dtype=bool)
        for k, step in enumerate(self.steps):
            if k:
                alive &= step["moved"][r]
            if not alive.any():
                break
            letter = step["letter"][r]
            ret = np.where(alive, ret + disc * task.reward_table[e, letter], ret)
            disc = np.where(alive, disc * task.discount_table[e, letter], disc)
            e = np.where(alive, auto.next[e, letter], e)
            last = np.where(alive, k, last)
            terminal = np.where(alive, task.terminal[e], terminal)
            alive &= ~terminal & ~step["stop"][r]
        next_features = np.stack([s["next_features"] for s in self.steps])[last, r]
        next_available = np.stack([s["next_available"] for s in self.steps])[last, r]
        m = len(r)
        positions = buffer.add(
            obs=product.observe(start, first["features"][r]),
            action=first["action"][r],
            reward=ret,
            discount=disc,
            next_obs=product.observe(e, next_features),
            next_mask=product.task.action_mask(next_available, e),
            terminal=terminal,
            env_move=np.zeros(m, dtype=bool),
            displacement=np.zeros((m, 2), np.float32),
            disp_class=np.zeros(m, np.int64),
            safe_next=np.ones(m, np.float32),
        )
        if self.bound is not None:
            self.bound.note(buffer, positions, r, first["tags"][0, r], first["tags"][1, r], start)

    def state_dict(self) -> dict:
        return {"steps": [dict(s) for s in self.steps], "pending": self.pending}

    def load_state_dict(self, d: dict) -> None:
        self.steps = deque(dict(s) for s in d["steps"])
        self.pending = d["pending"]
