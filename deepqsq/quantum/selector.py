"""The quantum action selector (Algorithm 2) for training: exact tables, sampled fast.

Per episode the noise level ``p`` comes from the schedule (the paper lowers it from
0.1 to 0.01 over training), rounded to ``resolution`` so that a handful of exact
tables serves a whole run; ``p_gate = p_meas = p`` unless ``p_meas`` is fixed. For
every number ``M`` of available actions the selector holds ``P(action | marked)``
(with rejection), and a selection is: mark the best action of ``Q + beta Q_s`` (ties
at random), then draw the measured action from the marked row: two uniforms.
Evaluation is greedy (the noise never lets exploration vanish: with ``p = 0.01`` the
marked action has probability about 0.82 for 2 qubits and 0.49 for 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from deepqsq.explore.schedules import Schedule
from deepqsq.explore.selectors import MARKED_TABLE
from deepqsq.quantum.distribution import action_table, check_probability


@dataclass(frozen=True)
class QuantumSelector:
    """Algorithm 2 with the exact outcome tables.

    Attributes:
        schedule: The noise level ``p`` per episode.
        p_meas: A fixed readout flip probability, or None to use ``p`` (the paper).
        resolution: Noise levels are rounded to multiples of this.

    """

    schedule: Schedule
    p_meas: float | None = None
    resolution: float = 0.005
    kind: int = MARKED_TABLE
    n_uniforms: int = 2
    _tables: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.p_meas is not None:
            check_probability("p_meas", self.p_meas)
        if not 0 < self.resolution <= 1:
            raise ValueError(f"resolution = {self.resolution!r} must lie in (0, 1]")

    def parameter(self, episode: int) -> float:
        """The noise level ``p_gate`` of an episode, rounded to ``resolution``."""
        p = min(max(self.schedule(episode), 0.0), 1.0)
        return float(min(1.0, round(round(p / self.resolution) * self.resolution, 12)))

    def table(self, parameter: float, n_actions: int) -> np.ndarray:
        """float ``(U + 1, U, U)``: for ``M`` available actions, row ``marked`` holds the
        cumulative ``P(action | marked)`` over the ``M`` actions (``U = n_actions``).
        """
        key = (parameter, n_actions)
        out = self._tables.get(key)
        if out is None:
            p_meas = parameter if self.p_meas is None else self.p_meas
            out = np.zeros((n_actions + 1, n_actions, n_actions))
            for m in range(1, n_actions + 1):
                out[m, :m, :m] = np.cumsum(action_table(m, parameter, p_meas), axis=1)
            out.setflags(write=False)
            self._tables[key] = out
        return out
