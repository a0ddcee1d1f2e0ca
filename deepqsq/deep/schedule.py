"""Linear schedules over a run's environment steps (``dqn.lr_decay_steps`` after
``dqn.lr_decay_start``, ``dqn.priority_beta_steps``).
"""

from __future__ import annotations


def linear_schedule(start: float, end: float, steps: int, span: int, begin: int = 0) -> float:
    """A value after ``steps`` environment steps: ``start`` for the first ``begin`` steps,
    then linear from ``start`` to ``end`` over ``span`` more, then ``end`` (``span = 0``:
    ``start`` throughout). The learning rate of ``dqn.lr_decay_steps`` (``begin``:
    ``dqn.lr_decay_start``) and the importance exponent of ``dqn.priority_beta_steps``.
    """
    if span <= 0:
        return start
    return start + min(max(steps - begin, 0) / span, 1.0) * (end - start)
