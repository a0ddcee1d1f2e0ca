"""The Water world's physics as arrays (:class:`WaterArrays`: ``n`` copies of one map),
the constants of the published world and the reader of a map's JSON form. Stepped by
the single env (:mod:`envs.rm.water`), deep mode's copies and the vector env
(:mod:`envs.rm.water_batch`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deepqsq.errors import EnvError

SIZE = 400.0
"""The box's width and height."""
DT = 0.1
"""Time per step."""
BALL_SPEED = 30.0
"""The balls' speed (the relative velocities are scaled by it plus the agent's top speed)."""
COLOURS = "abcdef"
DIRECTIONS = np.array([(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)])
"""none, up, right, down, left."""


def read_state(state) -> dict:
    """A map (a mapping, or the path of a JSON file holding one) as the arrays the
    physics needs.

    Raises:
        EnvError: An unreadable file or a malformed map (one line).

    """
    if isinstance(state, (str, Path)):
        try:
            state = json.loads(Path(state).read_text())
        except (OSError, ValueError) as exc:
            raise EnvError(f"water world state {str(state)!r}: {type(exc).__name__}: {exc}") from None
    if not isinstance(state, dict) or "agent" not in state or "balls" not in state:
        raise EnvError("water world state: a mapping with 'agent' and 'balls' is needed")
    try:
        a = state["agent"]
        agent = (np.array(a["pos"], float), np.array(a["vel"], float), float(a["radius"]))
        dv, vmax = float(a.get("vel_delta", 30.0)), float(a.get("vel_max", 90.0))
        balls = [
            (str(b["color"]), np.array(b["pos"], float), np.array(b["vel"], float), float(b["radius"]))
            for b in state["balls"]
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise EnvError(f"water world state: a field is missing or not a number ({exc})") from None
    for colour, pos, vel, _ in balls:
        if colour not in COLOURS or pos.shape != (2,) or vel.shape != (2,):
            raise EnvError(f"water world state: ball {colour!r} needs a colour in {COLOURS} and 2-D pos and vel")
    return {"agent": agent, "dv": dv, "vmax": vmax, "balls": balls}


class WaterArrays:
    """The physics of ``n`` copies of one map, as arrays (the one implementation: the
    single env is ``n = 1``, deep mode's copies and the vector env are more rows).

    Args:
        s: A map as :func:`read_state` returns it.
        n: Copies.

    Attributes:
        agent_pos, agent_vel: float ``(n, 2)``.
        pos, vel: float ``(n, B, 2)``: the balls.
        touched: bool ``(n, B)``: the balls the agent touched after the previous step.

    """

    def __init__(self, s: dict, n: int) -> None:
        self.map = s
        self.n = int(n)
        self.dv, self.vmax = s["dv"], s["vmax"]
        pos, vel, r = s["agent"]
        self._agent0 = (np.asarray(pos, float), np.asarray(vel, float))
        self.agent_radius = float(r)
        self.colours = np.array([c for c, *_ in s["balls"]])
        self.colour_index = np.array([COLOURS.index(c) for c in self.colours], dtype=np.int64)
        self._pos0 = np.array([p for _, p, _, _ in s["balls"]], dtype=float)
        self._vel0 = np.array([v for _, _, v, _ in s["balls"]], dtype=float)
        self.radius = np.array([r for *_, r in s["balls"]], dtype=float)
        b = len(self.colours)
        self.feature_dim = 4 + 4 * b
        self.agent_pos = np.zeros((self.n, 2))
        self.agent_vel = np.zeros((self.n, 2))
        self.pos = np.zeros((self.n, b, 2))
        self.vel = np.zeros((self.n, b, 2))
        self.touched = np.zeros((self.n, b), dtype=bool)
        self.reset(np.arange(self.n))

    def resized(self, n: int) -> WaterArrays:
        """``n`` fresh copies of the same map."""
        return WaterArrays(self.map, n)

    def _touching(self, rows: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(self.pos[rows] - self.agent_pos[rows, None, :], axis=2)
        return d <= self.radius + self.agent_radius

    def reset(self, rows: np.ndarray) -> None:
        """Put ``rows`` back in the map's start state."""
        self.agent_pos[rows], self.agent_vel[rows] = self._agent0
        self.pos[rows], self.vel[rows] = self._pos0, self._vel0
        self.touched[rows] = self._touching(rows)

    @staticmethod
    def _bounce(pos: np.ndarray, vel: np.ndarray, radius) -> None:
        for k in range(2):
            low, high = pos[..., k] - radius < 0, pos[..., k] + radius > SIZE
            pos[..., k] = np.where(low, radius, np.where(high, SIZE - radius, pos[..., k]))
            vel[..., k] = np.where(low | high, -vel[..., k], vel[..., k])

    def step(self, actions: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """One step of ``rows`` with ``actions`` (one per row, 0-4); returns bool
        ``(len(rows), B)``: the balls whose contact fires now (read before the move).
        """
        now = self._touching(rows)
        fired = now & ~self.touched[rows]
        self.touched[rows] = now
        vel = np.clip(self.agent_vel[rows] + self.dv * DIRECTIONS[actions], -self.vmax, self.vmax)
        apos = self.agent_pos[rows] + DT * vel
        self._bounce(apos, vel, self.agent_radius)
        self.agent_pos[rows], self.agent_vel[rows] = apos, vel
        pos = self.pos[rows] + DT * self.vel[rows]
        bvel = self.vel[rows]
        self._bounce(pos, bvel, self.radius)
        self.pos[rows], self.vel[rows] = pos, bvel
        return fired

    def features(self) -> np.ndarray:
        """float32 ``(n, 4 + 4B)``: the published observation of every copy."""
        n = self.n
        out = np.empty((n, self.feature_dim), dtype=np.float32)
        out[:, 0:2] = self.agent_pos / SIZE
        out[:, 2:4] = self.agent_vel / self.vmax
        rel_pos = (self.pos - self.agent_pos[:, None, :]) / SIZE
        rel_vel = (self.vel - self.agent_vel[:, None, :]) / (BALL_SPEED + self.vmax)
        out[:, 4:] = np.concatenate([rel_pos, rel_vel], axis=2).reshape(n, -1)
        return out

    def colour_masks(self, fired: np.ndarray) -> np.ndarray:
        """int64 ``(rows,)``: the fired colours as bit masks over :data:`COLOURS`."""
        bits = np.left_shift(1, self.colour_index)
        return np.bitwise_or.reduce(np.where(fired, bits, 0), axis=1).astype(np.int64)

    def snapshot(self) -> dict:
        return {k: getattr(self, k).copy() for k in ("agent_pos", "agent_vel", "pos", "vel", "touched")}

    def restore(self, snap: dict) -> None:
        for k, v in snap.items():
            getattr(self, k)[...] = v


def colour_labels(mask: int) -> tuple[str, ...]:
    """The colours of a bit mask over :data:`COLOURS`, in order."""
    return tuple(c for i, c in enumerate(COLOURS) if (mask >> i) & 1)
