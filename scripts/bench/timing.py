"""Timing helpers shared by the deep benchmarks (``deep.py``, ``ppo.py``)."""

from __future__ import annotations

import time


class Clock:
    """Exclusive wall time per category: a wrapped call's time goes to its own category,
    not to the wrapped call it runs inside (so the categories add up to the whole).
    """

    def __init__(self) -> None:
        self.total: dict[str, float] = {}
        self._stack: list[list] = []

    def wrap(self, key: str, f):
        def timed(*args, **kwargs):
            now = time.perf_counter()
            if self._stack:
                parent = self._stack[-1]
                self.total[parent[0]] = self.total.get(parent[0], 0.0) + now - parent[1]
            self._stack.append([key, now])
            try:
                return f(*args, **kwargs)
            finally:
                end = time.perf_counter()
                name, t = self._stack.pop()
                self.total[name] = self.total.get(name, 0.0) + end - t
                if self._stack:
                    self._stack[-1][1] = end

        return timed

    def patch(self, obj, name: str, key: str) -> None:
        """Time ``obj.name`` (an instance's method or a module's function) under ``key``."""
        setattr(obj, name, self.wrap(key, getattr(obj, name)))


def time_sb3_envs(clock: Clock, vec) -> None:
    """Time a Stable-Baselines3 ``DummyVecEnv`` of ``ProductEnv`` copies: its loop and
    the product's step as ``product``, the gymnasium env inside each copy as ``env``.
    """
    clock.patch(vec, "step_wait", "product")  # DummyVecEnv's loop and ProductEnv.step
    for copy in vec.envs:
        clock.patch(copy.env, "step", "env")  # the gymnasium env inside each ProductEnv
