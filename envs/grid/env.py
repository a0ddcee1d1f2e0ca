"""The grid-world family: ``deepqsq/GridWorld-v0`` and its native vector version.

Keyword arguments (both classes):

* ``layout``: layout text in the notation of :mod:`envs.grid.layout` (or a list of
  row strings);
* ``dynamics``: ``"deterministic"`` (default), ``"sideways"`` or ``"uniform"``;
* ``p``: the probability of the stochastic dynamics;
* ``start_exclude``: labels of cells not used as random starts (no ``S`` in layout);
* ``observation``: ``"index"`` (default; ``Discrete(n_cells)``, the state index of
  the exact model), ``"coords"`` (``Box`` of ``(row, col)`` scaled to ``[0, 1]``) or
  ``"rowcol"`` (``Box`` of a one-hot row followed by a one-hot column: ``rows + cols``
  features, a good input for networks on large grids);
* ``label_noise``: probability in ``[0, 1)`` that the agent's safety sensor reports
  the wrong safety status of the cell entered (Eq. 21's noisy labels; default 0). The
  automaton still reads the true labels; ``info["sensor_flipped"]`` says whether the
  sensor's reading of the cell entered is wrong (one extra uniform per step when the
  noise is positive; the agent's observed status is the true one flipped), and the
  tabular learner, which simulates the model itself, draws the same noise;
* ``default_formula``: the task trained when a config gives none.

Actions are ``up, down, left, right`` (:data:`envs.grid.layout.ACTIONS`). ``info``
adds ``cell`` (``(row, col)``) to the model-env keys.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from deepqsq.contract import GridGeometry
from deepqsq.errors import LayoutError
from envs.grid.layout import ACTIONS, GridLayout, grid_model
from envs.model_env import ModelEnv, ModelVectorEnv

OBSERVATIONS = ("index", "coords", "rowcol")


def grid_features(layout: GridLayout, cells: np.ndarray, mode: str) -> tuple[gym.Space, np.ndarray] | None:
    """``(space, table)`` of the feature observations (``table[s]`` for state ``s``),
    or None for ``index``.
    """
    if mode == "coords":
        scale = np.array([max(layout.rows - 1, 1), max(layout.cols - 1, 1)], dtype=np.float32)
        table = (cells / scale).astype(np.float32)
        return gym.spaces.Box(0.0, 1.0, shape=(2,), dtype=np.float32), table
    if mode == "rowcol":
        table = np.zeros((len(cells), layout.rows + layout.cols), dtype=np.float32)
        table[np.arange(len(cells)), cells[:, 0]] = 1.0
        table[np.arange(len(cells)), layout.rows + cells[:, 1]] = 1.0
        return gym.spaces.Box(0.0, 1.0, shape=(layout.rows + layout.cols,), dtype=np.float32), table
    return None


class _GridMixin:
    layout: GridLayout
    observation_mode: str

    def _setup_grid(
        self,
        layout: str | Sequence[str] | GridLayout,
        dynamics: str,
        p: float | None,
        start_exclude: Sequence[str],
        observation: str,
        label_noise: float = 0.0,
        default_formula: str | None = None,
    ):
        if observation not in OBSERVATIONS:
            raise LayoutError(f"observation {observation!r} is unknown; choose one of {', '.join(OBSERVATIONS)}")
        if not (isinstance(label_noise, (int, float)) and 0.0 <= label_noise < 1.0):
            raise LayoutError(f"label_noise = {label_noise!r} must lie in [0, 1)")
        self.label_noise = float(label_noise)
        self.default_formula = default_formula
        self.layout = layout if isinstance(layout, GridLayout) else GridLayout.parse(layout)
        self.observation_mode = observation
        self.dynamics, self.p = dynamics, p
        self.cells = np.array(self.layout.cells, dtype=np.int64)
        return grid_model(self.layout, dynamics, p, start_exclude)

    def _observation_table(self) -> tuple[gym.Space, np.ndarray]:
        return grid_features(self.layout, self.cells, self.observation_mode) or super()._observation_table()

    def state_of_cell(self, row: int, col: int) -> int:
        """The state index of a non-obstacle cell."""
        return self.grid_geometry().state_of_cell(row, col)

    def grid_geometry(self) -> GridGeometry:
        """Rows, columns and cells (deepqsq contract)."""
        lay = self.layout
        return GridGeometry(lay.rows, lay.cols, self.cells, lay.obstacle, lay.absorbing, lay.labels)

    def batched(self, aps, unsafe, n: int):
        """``n`` array copies for deep mode: the observation's features (one-hot row and
        column for ``index``), and the cells for learned safety values.
        """
        from deepqsq.product.batch_env import ModelBatchEnv

        mode = self.observation_mode if self.observation_mode != "index" else "rowcol"
        _, table = grid_features(self.layout, self.cells, mode)
        return ModelBatchEnv(self.model, aps, unsafe, n, table, cells=self.cells)

    def render_text(self, state: int | None) -> str:
        """The layout with the agent drawn as ``@``."""
        rows = self.layout.to_text().splitlines()
        grid = [r.split() for r in rows]
        if state is not None:
            r, c = self.cells[state]
            grid[r][c] = "@"
        width = max(len(t) for row in grid for t in row)
        return "\n".join(" ".join(t.ljust(width) for t in row) for row in grid) + "\n"


class GridWorldEnv(_GridMixin, ModelEnv):
    """A labelled grid world (single run). See the module docstring for arguments."""

    metadata = {"render_modes": ["ansi"], "render_fps": 4}
    action_names = ACTIONS

    def __init__(
        self,
        layout: str | Sequence[str] | GridLayout,
        dynamics: str = "deterministic",
        p: float | None = None,
        start_exclude: Sequence[str] = (),
        observation: str = "index",
        render_mode: str | None = None,
        label_noise: float = 0.0,
        default_formula: str | None = None,
    ) -> None:
        model = self._setup_grid(layout, dynamics, p, start_exclude, observation, label_noise, default_formula)
        super().__init__(model, render_mode=render_mode)

    def state_info(self, state: int) -> dict[str, Any]:
        info = super().state_info(state)
        info["cell"] = tuple(int(x) for x in self.cells[state])
        return info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self.label_noise > 0:  # the safety sensor's reading of this cell is wrong
            info["sensor_flipped"] = bool(self.np_random.random() < self.label_noise)
        return obs, reward, terminated, truncated, info

    def render(self) -> str | None:
        if self.render_mode == "ansi":
            return self.render_text(self.state)
        return None


class GridWorldVectorEnv(_GridMixin, ModelVectorEnv):
    """The native vector version of :class:`GridWorldEnv` (same transition law)."""

    def __init__(
        self,
        layout: str | Sequence[str] | GridLayout,
        dynamics: str = "deterministic",
        p: float | None = None,
        start_exclude: Sequence[str] = (),
        observation: str = "index",
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        label_noise: float = 0.0,
        default_formula: str | None = None,
    ) -> None:
        model = self._setup_grid(layout, dynamics, p, start_exclude, observation, label_noise, default_formula)
        super().__init__(model, num_envs=num_envs, max_episode_steps=max_episode_steps, render_mode=render_mode)
