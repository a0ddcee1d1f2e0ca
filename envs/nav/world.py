"""A continuous 2-D navigation world with labelled regions (numpy, batched).

The agent is a point in the unit square. Action ``i`` of ``k`` moves it by ``step`` in
heading ``2 pi i / k`` (0 = east, counter-clockwise), plus Gaussian noise of standard
deviation ``sigma`` per coordinate; the walls of the square stop it (positions are
clipped). A region is a circle or a polygon with one label; the labels of a position
are those of the regions containing it (sets of propositions, as on the grids).

Everything is batched: ``step`` moves ``n`` positions at once from given noise, so
the single gymnasium env, its vector version and the deep learner's batched product
share one transition law.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from deepqsq.errors import EnvError

HEADINGS = (4, 8, 16, 32)


@dataclass(frozen=True)
class Region:
    """A labelled circle (``center``, ``radius``) or polygon (``vertices``)."""

    label: str
    center: tuple[float, float] | None = None
    radius: float | None = None
    vertices: tuple[tuple[float, float], ...] | None = None

    def contains(self, pos: np.ndarray) -> np.ndarray:
        """bool ``(n,)`` for positions ``(n, 2)``."""
        if self.vertices is None:
            d = pos - np.asarray(self.center)
            return (d * d).sum(axis=-1) <= self.radius**2
        # Even-odd ray casting.
        x, y = pos[..., 0], pos[..., 1]
        inside = np.zeros(pos.shape[:-1], dtype=bool)
        v = np.asarray(self.vertices)
        for (x1, y1), (x2, y2) in zip(v, np.roll(v, -1, axis=0), strict=True):
            crosses = (y1 > y) != (y2 > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            inside ^= crosses & (x < x_at)
        return inside

    @classmethod
    def parse(cls, spec: dict) -> Region:
        """A region from ``{"label": "goal", "circle": [x, y, r]}`` or
        ``{"label": "unsafe", "polygon": [[x, y], ...]}``.
        """
        if not isinstance(spec, dict) or "label" not in spec:
            raise EnvError(f"region {spec!r} needs a label and a circle or polygon")
        label = spec["label"]
        if "circle" in spec:
            x, y, r = (float(v) for v in spec["circle"])
            if r <= 0:
                raise EnvError(f"region {label!r}: radius must be positive")
            return cls(label=label, center=(x, y), radius=r)
        if "polygon" in spec:
            verts = tuple((float(a), float(b)) for a, b in spec["polygon"])
            if len(verts) < 3:
                raise EnvError(f"region {label!r}: a polygon needs at least 3 vertices")
            return cls(label=label, vertices=verts)
        raise EnvError(f"region {label!r}: give circle: [x, y, r] or polygon: [[x, y], ...]")


DEFAULT_REGIONS = (
    {"label": "goal1", "circle": [0.85, 0.15, 0.08]},
    {"label": "goal2", "circle": [0.15, 0.85, 0.08]},
    {"label": "unsafe", "circle": [0.5, 0.5, 0.14]},
    {"label": "unsafe", "polygon": [[0.62, 0.78], [0.9, 0.78], [0.9, 0.9], [0.62, 0.9]]},
    {"label": "unsafe", "circle": [0.3, 0.22, 0.07]},
)
"""Two goals in opposite corners, unsafe regions between them and beside the paths."""


class NavWorld:
    """The dynamics and labelling of the navigation world.

    Args:
        headings: Number of heading actions ``k`` (4, 8, 16 or 32).
        step: Distance moved per step.
        sigma: Standard deviation of the motion noise per coordinate.
        regions: Region specs (see :meth:`Region.parse`).
        start: Fixed start position, or None for uniform starts outside unsafe regions.

    """

    def __init__(
        self,
        headings: int = 8,
        step: float = 0.04,
        sigma: float = 0.01,
        regions: Sequence[dict] = DEFAULT_REGIONS,
        start: Sequence[float] | None = (0.1, 0.1),
    ) -> None:
        if headings not in HEADINGS:
            raise EnvError(f"headings = {headings!r}; choose one of {', '.join(map(str, HEADINGS))}")
        if not 0 < step <= 0.5:
            raise EnvError(f"step = {step!r} must lie in (0, 0.5]")
        if not 0 <= sigma <= 0.5:
            raise EnvError(f"sigma = {sigma!r} must lie in [0, 0.5]")
        self.headings = headings
        self.step = float(step)
        self.sigma = float(sigma)
        self.regions = tuple(Region.parse(r) for r in regions)
        self.label_names = tuple(sorted({r.label for r in self.regions}))
        if start is not None:
            start = np.asarray(start, dtype=float)
            if start.shape != (2,) or (start < 0).any() or (start > 1).any():
                raise EnvError(f"start = {start.tolist()} must be a point of the unit square")
        self.start = start
        angles = 2 * np.pi * np.arange(headings) / headings
        self.moves = self.step * np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def label_mask(self, pos: np.ndarray) -> np.ndarray:
        """int64 ``(n,)``: bit ``i`` set iff ``pos`` lies in a region labelled ``label_names[i]``."""
        out = np.zeros(pos.shape[0], dtype=np.int64)
        for r in self.regions:
            out |= r.contains(pos).astype(np.int64) << self.label_names.index(r.label)
        return out

    def labels(self, mask: int) -> tuple[str, ...]:
        """The labels of a label mask."""
        return tuple(p for i, p in enumerate(self.label_names) if (mask >> i) & 1)

    def sample_start(
        self, rng: np.random.Generator, n: int, exclude: frozenset[str] = frozenset({"unsafe"})
    ) -> np.ndarray:
        """``(n, 2)`` start positions (the fixed start, or uniform outside ``exclude`` regions)."""
        if self.start is not None:
            return np.tile(self.start, (n, 1))
        bad = sum(1 << self.label_names.index(p) for p in exclude if p in self.label_names)
        out = np.empty((n, 2))
        todo = np.arange(n)
        while len(todo):
            cand = rng.random((len(todo), 2))
            ok = (self.label_mask(cand) & bad) == 0
            out[todo[ok]] = cand[ok]
            todo = todo[~ok]
        return out

    def move(self, pos: np.ndarray, actions: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """Next positions: heading move plus ``sigma * noise`` (standard normal), clipped."""
        return np.clip(pos + self.moves[actions] + self.sigma * noise, 0.0, 1.0)
