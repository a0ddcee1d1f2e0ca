"""Experience replay: a plain ring buffer of preallocated tensors.

Each transition of the product holds the network input before and after, the action,
reward and discount (Eq. 11-13), the terminal flag, the actions available after (for
the masked max of the target), and what the learned safety values train on: whether
it was an environment move, its displacement, and the safety status of the state
entered. ``scripts/bench/deep.py`` measures this buffer against torchrl's
``ReplayBuffer`` with a ``LazyTensorStorage``; the plain one was faster for this
workload (see docs/deep.md), so the learner uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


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
    env_move: torch.Tensor
    displacement: torch.Tensor
    disp_class: torch.Tensor
    safe_next: torch.Tensor


class ReplayBuffer:
    """A ring buffer of ``capacity`` transitions.

    Args:
        capacity: Number of transitions kept.
        obs_dim: Size of the network input.
        n_actions: Product actions (mask width).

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
    )

    def __init__(self, capacity: int, obs_dim: int, n_actions: int) -> None:
        self.capacity = int(capacity)
        self.size = 0
        self.pos = 0
        shapes = {"obs": (obs_dim,), "mask": (n_actions,)}
        self.data = {
            name: torch.zeros((self.capacity, *(shapes[s] if isinstance(s, str) else s)), dtype=dt)
            for name, s, dt in self.FIELDS
        }

    def add(self, **arrays: np.ndarray) -> None:
        """Append a batch of transitions (numpy arrays with a leading batch axis)."""
        m = len(arrays["action"])
        if m == 0:
            return
        idx = (self.pos + np.arange(m)) % self.capacity
        t_idx = torch.from_numpy(idx)
        for name, value in arrays.items():
            self.data[name][t_idx] = torch.as_tensor(value, dtype=self.data[name].dtype)
        self.pos = int((self.pos + m) % self.capacity)
        self.size = min(self.capacity, self.size + m)

    def sample(self, batch_size: int, rng: np.random.Generator, device: torch.device) -> Batch:
        """A uniform minibatch drawn with the run's generator."""
        idx = torch.from_numpy(rng.integers(0, self.size, size=batch_size))
        return Batch(**{name: t[idx].to(device, non_blocking=True) for name, t in self.data.items()})

    def state_dict(self) -> dict:
        n = self.size
        return {"size": self.size, "pos": self.pos, "data": {k: v[:n].clone() for k, v in self.data.items()}}

    def load_state_dict(self, d: dict) -> None:
        self.size, self.pos = d["size"], d["pos"]
        for k, v in d["data"].items():
            self.data[k][: len(v)] = v
