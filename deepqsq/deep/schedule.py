"""Linear schedules over a run's environment steps (``dqn.lr_decay_steps``,
``dqn.priority_beta_steps``).
"""

from __future__ import annotations


def linear_schedule(start: float, end: float, steps: int, span: int) -> float:
    """A value after ``steps`` environment steps: linear from ``start`` to ``end`` over
    ``span``, then ``end`` (``span = 0``: ``start``). The learning rate of
    ``dqn.lr_decay_steps`` and the importance exponent of ``dqn.priority_beta_steps``.
    """
    if span <= 0:
        return start
    return start + min(steps / span, 1.0) * (end - start)
