"""Experience replay: a plain ring buffer of preallocated tensors.

Each transition of the product holds the network input before and after, the action,
reward and discount (Eq. 11-13), the terminal flag, the actions available after (for
the masked max of the target), and what the learned safety values train on: whether
it was an environment move, its displacement, and the safety status of the state
entered; and, with ``dqn.return_bound``, a lower bound on the target
(:mod:`deepqsq.deep.bound`; ``-inf`` where there is none). With ``dqn.prioritized`` the
draws follow the transitions' priorities (:mod:`deepqsq.deep.priority`). ``scripts/bench/deep.py``
measures this buffer against torchrl's ``ReplayBuffer`` with a ``LazyTensorStorage``;
the plain one was faster for this workload (see docs/deep.md), so the learner uses it.
Stores and draws go through numpy views of the tensors' memory (a contiguous slice per
field where the ring does not wrap, a ``take`` per field for a draw): a torch indexing
call per field costs several times more at these sizes, with the same values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from deepqsq.deep.priority import Priorities


@dataclass
class Batch:
    """A minibatch (tensors on the learner's device)."""

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    discount: torch.Tensor
    next_obs: torch.Tensor
    next_mask: torch.Tensor
    terminal: torch.Tensor
    env_move: torch.Tensor | None = None
    displacement: torch.Tensor | None = None
    disp_class: torch.Tensor | None = None
    safe_next: torch.Tensor | None = None
    """What the learned safety values train on (None where the buffer leaves them out:
    :meth:`ReplayBuffer.leave_out`)."""
    bound: torch.Tensor | None = None
    """``(B,)`` lower bounds on the targets (``-inf``: none; None: the buffer leaves them
    out, the run keeps no bounds)."""
    weight: torch.Tensor | None = None
    """With ``dqn.prioritized``: ``(B,)`` importance weights of the losses (else none)."""
    slot: np.ndarray | None = None
    """With ``dqn.prioritized``: int64 ``(B,)`` buffer slots drawn, -1 for transitions
    from elsewhere (elite episodes), whose priorities the update writes back."""


class ReplayBuffer:
    """A ring buffer of ``capacity`` transitions.

    Args:
        capacity: Number of transitions kept.
        obs_dim: Size of the network input.
        n_actions: Product actions (mask width).
        priority_alpha: With ``dqn.prioritized``, the exponent of the priorities
            (:class:`~deepqsq.deep.priority.Priorities`); ``None``: uniform draws.

    """

    FIELDS = (
        ("obs", "obs", torch.float32),
        ("action", (), torch.int64),
        ("reward", (), torch.float32),
        ("discount", (), torch.float32),
        ("next_obs", "obs", torch.float32),
        ("next_mask", "mask", torch.bool),
        ("terminal", (), torch.bool),
        ("env_move", (), torch.bool),
        ("displacement", (2,), torch.float32),
        ("disp_class", (), torch.int64),
        ("safe_next", (), torch.float32),
        ("bound", (), torch.float32),
    )
    DEFAULTS = {"bound": float("-inf")}
    """Fields an :meth:`add` may leave out, and the value they then get."""

    def __init__(self, capacity: int, obs_dim: int, n_actions: int, priority_alpha: float | None = None) -> None:
        self.capacity = int(capacity)
        self.priorities = None if priority_alpha is None else Priorities(self.capacity, priority_alpha)
        self.size = 0
        self.pos = 0
        self.added = 0
        shapes = {"obs": (obs_dim,), "mask": (n_actions,)}
        self.data = {
            name: torch.zeros((self.capacity, *(shapes[s] if isinstance(s, str) else s)), dtype=dt)
            for name, s, dt in self.FIELDS
        }
        for name, value in self.DEFAULTS.items():
            self.data[name].fill_(value)
        self._np = {name: t.numpy() for name, t in self.data.items()}
        """numpy views of :attr:`data` (the same memory): what stores and draws index."""
        self._drawn = dict(self._np)
        """The fields a draw returns (:meth:`leave_out`)."""

    def leave_out(self, names) -> None:
        """Draw the fields ``names`` no more (they come back as None in a :class:`Batch`):
        those no part of the run reads, e.g. the safety fields without learned safety
        values. Stores and checkpoints keep every field.
        """
        unknown = set(names) - {"env_move", "displacement", "disp_class", "safe_next", "bound"}
        if unknown:
            raise ValueError(f"ReplayBuffer.leave_out: {sorted(unknown)} are always drawn")
        self._drawn = {k: v for k, v in self._np.items() if k not in set(names)}

    def add(self, **arrays: np.ndarray) -> np.ndarray:
        """Append a batch of transitions (numpy arrays with a leading batch axis; the
        fields of :attr:`DEFAULTS` may be left out).

        Returns:
            int64 ``(m,)``: the transitions' absolute positions (the count of transitions
            added before each), what :meth:`set_bound` takes.

        """
        m = len(arrays["action"])
        if m == 0:
            return np.zeros(0, dtype=np.int64)
        pos = self.pos
        idx = slice(pos, pos + m) if pos + m <= self.capacity else (pos + np.arange(m)) % self.capacity
        store = self._np
        for name, value in arrays.items():
            store[name][idx] = value
        for name, value in self.DEFAULTS.items():
            if name not in arrays:
                store[name][idx] = value
        if self.priorities is not None:
            self.priorities.added(np.arange(pos, pos + m) if isinstance(idx, slice) else idx)
        self.pos = int((pos + m) % self.capacity)
        self.size = min(self.capacity, self.size + m)
        positions = self.added + np.arange(m, dtype=np.int64)
        self.added += m
        return positions

    def set_bound(self, positions: np.ndarray, values: np.ndarray) -> None:
        """Write lower bounds on the targets (``dqn.return_bound``) of the transitions at
        absolute ``positions``; those overwritten since are skipped.
        """
        keep, idx = self._held(positions)
        self.data["bound"][idx] = torch.as_tensor(np.asarray(values)[keep], dtype=torch.float32)

    def rows(self, positions: np.ndarray) -> dict[str, torch.Tensor]:
        """Copies of the transitions at absolute ``positions`` that are still held (those
        overwritten since are skipped), one tensor per field (elite episodes,
        :mod:`deepqsq.deep.elite`).
        """
        _, idx = self._held(positions)
        return {name: t[idx].clone() for name, t in self.data.items()}

    def _held(self, positions: np.ndarray) -> tuple[np.ndarray, torch.Tensor]:
        """Which absolute ``positions`` are still held (not overwritten since), and their slots."""
        positions = np.asarray(positions, dtype=np.int64)
        keep = positions >= self.added - self.capacity
        return keep, torch.from_numpy(positions[keep] % self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator, device: torch.device, beta: float = 1.0) -> Batch:
        """A minibatch drawn with the run's generator: uniform; with priorities, by them,
        with the importance weights of exponent ``beta`` and the slots drawn.
        """
        if self.priorities is None:
            return Batch(**self._take(rng.integers(0, self.size, size=batch_size), device))
        slots, weight = self.priorities.draw(self.size, batch_size, beta, rng)
        return Batch(**self._take(slots, device), weight=torch.from_numpy(weight).to(device), slot=slots)

    def _take(self, slots: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
        """The fields of the transitions in ``slots``, as fresh tensors on ``device``."""
        if device.type == "cpu":
            return {name: torch.from_numpy(a.take(slots, axis=0)) for name, a in self._drawn.items()}
        return {
            name: torch.from_numpy(a.take(slots, axis=0)).to(device, non_blocking=True)
            for name, a in self._drawn.items()
        }

    def reprioritize(self, slots: np.ndarray, td_error: np.ndarray) -> None:
        """Write the latest errors of a prioritized minibatch back as priorities (slots
        ``-1``, transitions not from this buffer, are skipped).
        """
        mine = slots >= 0
        self.priorities.update(slots[mine], np.asarray(td_error)[mine])

    def state_dict(self) -> dict:
        n = self.size
        return {
            "size": self.size,
            "pos": self.pos,
            "added": self.added,
            "data": {k: v[:n].clone() for k, v in self.data.items()},
            "priorities": None if self.priorities is None else self.priorities.state_dict(n),
        }

    def load_state_dict(self, d: dict) -> None:
        self.size, self.pos = d["size"], d["pos"]
        self.added = d.get("added", self.size)
        for k, v in d["data"].items():
            self.data[k][: len(v)] = v
        if self.priorities is not None:
            self.priorities.load_state_dict(d["priorities"])
