"""Episodic lower bounds on ``Q`` (``dqn.return_bound``): what an episode earned is a
value the optimal policy reaches too.

In a product with deterministic moves (a deterministic environment, whatever its start;
the automaton is deterministic), the copy's later environment moves, read from the
automaton state of ``x`` on and taking none of the ε-moves the copy may have taken, are
one action sequence from ``(x, u)``, so their discounted return bounds ``Q*``:

    Q*(x, u) >= G(x, u) = sum_{j >= 0} (prod_{i<j} gamma_i) R'_j        (Eq. 11-12)

along the rest of the episode (the automaton run over the letters of those moves). Where
the episode earned its reward only after an ε-move (a task of the form ``F G a``), ``G``
misses that reward and is a weaker bound, still a sound one. With this option the Double DQN target becomes
``max(y, G)`` (:func:`deepqsq.deep.dqn.double_dqn_targets` then the bound), the
"optimality tightening" of He et al. (2017, ICLR) restricted to its lower bound, also
the core of self-imitation learning (Oh et al., 2018). A good episode, seen once, lifts
the values along its whole route at the next replay instead of one step per sweep of
bootstrapping: on the Water world, where every episode starts from the same state and
the balls move the same way each time, a short route found by chance is followed from
then on.

The bound of a relabelled transition (``agent.counterfactual``: the same move in another
automaton state ``e``) is the return of the same moves read from ``e``, so every stored
environment move gets one. With rewards that are never negative (Eq. 11, no shaping:
the loader refuses ``task.shaping`` with this option) the return of an episode cut short
by a step limit is a lower bound as well. ε-moves and the relabelled ε-moves get none
(``-inf``, the target unchanged).

The returns are known only when the copy's episode ends, so each stored move is noted
with its copy, episode and position, and its bound written into the replay buffer then
(:meth:`ReturnBound.end`): the table ``G[t, e]`` of the returns from every automaton
state ``e`` before move ``t`` follows the episode's letters backwards,

    G[T, e] = 0,   G[t, e] = R'(e, l) + gamma(e, l) * [not terminal(e')] * G[t + 1, e'],
    l = L(s_{t+1}),  e' = delta(e, l).

With stochastic dynamics ``G`` is a sample, not a bound, and the maximum is optimistic
(self-imitation); where the environment has an exact model whose moves are random the
run refuses the option.
"""

from __future__ import annotations

import numpy as np

from deepqsq.deep.elite import EliteReplay
from deepqsq.deep.replay import ReplayBuffer


class ReturnBound:
    """The episodic return bounds of one run's copies.

    Args:
        n: Copies of the environment.
        reward, discount: ``(E, letters)``: Eq. 11-12's tables of the task.
        terminal: bool ``(E,)``: the E-LDGBA states where a product episode ends.
        next_state: int ``(E, letters)``: the automaton's successor table.
        keep: Finished episodes per copy whose returns are kept for moves stored late
            (``dqn.n_step = n > 1``: a move is stored up to ``n - 1`` vector steps after
            it, by when ``n - 1`` more episodes of the copy can have ended: keep ``n``;
            0 with one-step transitions, which are stored at once).
        elite: With ``dqn.elite_episodes``, the run's
            :class:`~deepqsq.deep.elite.EliteReplay`: each ended episode is offered to it
            with its return from its first move, and a kept one's transitions are copied
            there as their bounds are written.

    """

    def __init__(
        self,
        n: int,
        reward: np.ndarray,
        discount: np.ndarray,
        terminal: np.ndarray,
        next_state: np.ndarray,
        keep: int = 0,
        elite: EliteReplay | None = None,
    ) -> None:
        self.keep = max(int(keep), 0)
        self.elite = elite
        self.reward = np.asarray(reward, dtype=np.float64)
        self.discount = np.asarray(discount, dtype=np.float64)
        self.terminal = np.asarray(terminal, dtype=bool)
        self.next_state = np.asarray(next_state, dtype=np.int64)
        self.n = int(n)
        self.episode = np.zeros(n, dtype=np.int64)
        self.moves = np.zeros(n, dtype=np.int64)
        self.letters = np.zeros((n, 64), dtype=np.int64)
        self.first_e = np.zeros(n, dtype=np.int64)  # the automaton state of each episode's first move
        self.pending: list[np.ndarray] = []  # (5, m) int64 rows: position, copy, episode, move, e
        self.last: dict[tuple[int, int], np.ndarray] = {}  # (copy, episode) -> G, the last `keep` per copy

    def moved(self, rows: np.ndarray, letters: np.ndarray, e: np.ndarray) -> np.ndarray:
        """Record that copies ``rows`` made an environment move from automaton states
        ``e`` into states labelled ``letters``; returns each one's position ``t`` in its
        episode.
        """
        rows = np.asarray(rows, dtype=np.int64)
        t = self.moves[rows].copy()
        self.first_e[rows[t == 0]] = np.asarray(e, dtype=np.int64)[t == 0]
        if len(rows) and t.max() >= self.letters.shape[1]:
            grown = np.zeros((self.n, 2 * self.letters.shape[1]), dtype=np.int64)
            grown[:, : self.letters.shape[1]] = self.letters
            self.letters = grown
        self.letters[rows, t] = letters
        self.moves[rows] += 1
        return t

    def tags(self, rows: np.ndarray) -> np.ndarray:
        """``(2, m)``: the episode and the position of the move each copy of ``rows``
        made last (call after :meth:`moved`).
        """
        return np.stack([self.episode[rows], self.moves[rows] - 1])

    def note(self, buffer: ReplayBuffer, positions: np.ndarray, rows, episode, t, e) -> None:
        """Transitions just stored at absolute ``positions`` of ``buffer``
        (:attr:`ReplayBuffer.added` order) start with move ``t`` of episode ``episode``
        of copy ``rows`` in automaton state ``e``; their bound is written when that
        episode ends (at once if it already has).
        """
        item = np.stack([np.asarray(a, dtype=np.int64) for a in (positions, rows, episode, t, e)])
        over = item[2] < self.episode[item[1]]
        if over.any():  # the n-step queue stores an episode's last moves after it ended
            late = item[:, over]
            for c, ep in {(int(c), int(ep)) for c, ep in zip(late[1], late[2], strict=True)}:
                g = self.last.get((c, ep))
                mine = late[:, (late[1] == c) & (late[2] == ep)]
                if g is not None:
                    buffer.set_bound(mine[0], g[mine[3], mine[4]])
                    if self.elite is not None and self.elite.wants((c, ep)):
                        self.elite.add((c, ep), buffer.rows(mine[0]))
            item = item[:, ~over]
        if len(item[0]):
            self.pending.append(item)

    def returns(self, row: int) -> np.ndarray:
        """``G[t, e]`` (``(T + 1, E)``) of copy ``row``'s running episode, from its letters."""
        T = int(self.moves[row])
        g = np.zeros((T + 1, self.reward.shape[0]))
        for t in range(T - 1, -1, -1):
            letter = self.letters[row, t]
            e1 = self.next_state[:, letter]
            go_on = np.where(self.terminal[e1], 0.0, g[t + 1, e1])
            g[t] = self.reward[:, letter] + self.discount[:, letter] * go_on
        return g

    def end(self, buffer: ReplayBuffer, rows: np.ndarray) -> None:
        """The episodes of copies ``rows`` ended: write their moves' bounds, start anew."""
        rows = np.asarray(rows, dtype=np.int64)
        rows = rows[self.moves[rows] > 0]
        if not len(rows):
            return
        done = np.zeros((5, 0), dtype=np.int64)
        if self.pending:
            items = np.concatenate(self.pending, axis=1) if len(self.pending) > 1 else self.pending[0]
            mine = np.isin(items[1], rows) & (items[2] == self.episode[items[1]])
            done, self.pending = items[:, mine], ([items[:, ~mine]] if (~mine).any() else [])
        for c in rows.tolist():
            g = self.returns(c)
            ep = int(self.episode[c])
            if self.keep:
                self.last[(c, ep)] = g
                self.last.pop((c, ep - self.keep), None)
            sel = done[:, done[1] == c]
            if len(sel[0]):
                buffer.set_bound(sel[0], g[sel[3], sel[4]])
            if self.elite is not None and self.elite.admit((c, ep), g[0, self.first_e[c]]):
                self.elite.add((c, ep), buffer.rows(sel[0]))
        self.episode[rows] += 1
        self.moves[rows] = 0

    def state_dict(self) -> dict:
        return {
            "episode": self.episode.copy(),
            "moves": self.moves.copy(),
            "letters": self.letters.copy(),
            "first_e": self.first_e.copy(),
            "elite": None if self.elite is None else self.elite.state_dict(),
            "pending": [p.copy() for p in self.pending],
            "last": {key: g.copy() for key, g in self.last.items()},
        }

    def load_state_dict(self, d: dict) -> None:
        self.episode, self.moves, self.letters = d["episode"].copy(), d["moves"].copy(), d["letters"].copy()
        self.first_e = d.get("first_e", np.zeros(self.n, dtype=np.int64)).copy()
        if self.elite is not None:
            self.elite.load_state_dict(d["elite"])
        self.pending = [p.copy() for p in d["pending"]]
        self.last = {(int(c), int(ep)): g.copy() for (c, ep), g in d["last"].items()}
