"""Elite episodes (``dqn.elite_episodes``): a run's best episodes, kept out of the ring
buffer and replayed in every minibatch.

With ``dqn.return_bound`` every stored move carries the return its episode earned after
it (:mod:`deepqsq.deep.bound`), but only as long as the ring buffer holds it: after
``dqn.buffer_size`` more transitions the episode is overwritten. An episode that found
a shorter route by exploration is then forgotten unless the greedy policy has come to
follow it by then; on the Water world a run settles on the first route it can repeat
(docs/reward_machines.md). This store keeps the transitions, bounds included, of the
``K`` episodes with the highest return from their first move,

    score = G[0, e_0]        (Eq. 11-12 along the episode's letters, from the automaton
                              state of its first environment move; :meth:`ReturnBound.returns`)

and only those with a positive score. Each minibatch draws ``dqn.elite_fraction`` of its
transitions uniformly from the kept ones, the rest from the ring buffer as before
(:meth:`deepqsq.deep.run_state.DeepRun.sample`). The store changes which transitions
are replayed, not the targets: in a deterministic product every bound is still a lower
bound on ``Q*``, so a route found once keeps lifting the values along it until the
greedy policy follows it, or until better episodes take its place. It is the
prioritised replay of good returns of self-imitation learning (Oh et al., 2018) in the
form of a fixed set of episodes.

A full store admits an episode only if it scores strictly above the lowest kept one,
which it then replaces (among equal lowest scores, the one kept longest). What is kept
of an episode is what carries a bound: its environment moves, their relabelled copies
(``agent.counterfactual``) and its n-step segments (``dqn.n_step``, some stored after
the episode ended); its ε-moves stay in the ring buffer only. The mixed minibatch also
trains what learns from the same batch (learned safety values, the novelty bonus), so
with ``bonus.kind: rnd`` the elite states lose their novelty faster.
"""

from __future__ import annotations

import numpy as np
import torch

Key = tuple[int, int]
"""An episode: (copy, the copy's episode count)."""


class EliteReplay:
    """The transitions of a run's ``k`` best episodes.

    Args:
        k: Episodes kept (at least 1).

    """

    def __init__(self, k: int) -> None:
        self.k = int(k)
        self.score: dict[Key, float] = {}  # insertion order: the oldest first
        self.chunks: dict[Key, list[dict[str, torch.Tensor]]] = {}
        self._cat: dict[str, torch.Tensor] | None = None

    def admit(self, key: Key, score: float) -> bool:
        """Offer the episode ``key`` that just ended with ``score``; returns whether it is
        kept (its transitions then go to :meth:`add`). A full store drops its lowest.
        """
        if not score > 0:
            return False
        if len(self.score) >= self.k:
            worst = min(self.score, key=self.score.__getitem__)  # the first of equal lowest: the oldest
            if not score > self.score[worst]:
                return False
            del self.score[worst], self.chunks[worst]
        self.score[key] = float(score)
        self.chunks[key] = []
        self._cat = None
        return True

    def wants(self, key: Key) -> bool:
        """Whether the episode ``key`` is kept (late n-step segments join it)."""
        return key in self.score

    def add(self, key: Key, rows: dict[str, torch.Tensor]) -> None:
        """Keep transitions (replay fields, a leading batch axis) of the kept episode ``key``."""
        if key in self.chunks and len(rows["action"]):
            self.chunks[key].append(rows)
            self._cat = None

    @property
    def size(self) -> int:
        """Transitions kept."""
        return sum(len(c["action"]) for chunks in self.chunks.values() for c in chunks)

    def _all(self) -> dict[str, torch.Tensor]:
        if self._cat is None:
            chunks = [c for cs in self.chunks.values() for c in cs]
            self._cat = {name: torch.cat([c[name] for c in chunks]) for name in chunks[0]} if chunks else {}
        return self._cat

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """``n`` transitions drawn uniformly (with the run's generator) from the kept ones."""
        data = self._all()
        idx = torch.from_numpy(rng.integers(0, len(data["action"]), size=n))
        return {name: t[idx] for name, t in data.items()}

    def state_dict(self) -> dict:
        return {
            "k": self.k,
            "episodes": [(key, self.score[key], list(self.chunks[key])) for key in self.score],
        }

    def load_state_dict(self, d: dict) -> None:
        self.k = int(d["k"])
        self.score = {(int(c), int(ep)): float(s) for (c, ep), s, _ in d["episodes"]}
        self.chunks = {(int(c), int(ep)): list(chunks) for (c, ep), _, chunks in d["episodes"]}
        self._cat = None
