"""Callbacks: the trainer's extension points (logging, custom evaluation, early looks).

Subclass :class:`Callback`, override what you need, and pass instances to
:func:`deepqsq.train` (``callbacks=[...]``). The trainer calls, in order:

* :meth:`Callback.on_training_start` once (also when a run is resumed);
* :meth:`Callback.on_episode_end` after every episode, with that episode's
  per-run metrics (the ``metrics.csv`` columns, docs/training.md "Outputs");
* :meth:`Callback.on_evaluation` after every periodic evaluation
  (``train.eval_every``), with the ``evaluations.csv`` rows it added;
* :meth:`Callback.on_training_end` with the final summary (not after Ctrl-C).

Time spent in callbacks is not counted in the run's wall time. A callback must not
change the learner: training gives the same result with or without it.

:class:`TensorBoardLogger` writes the metrics as TensorBoard scalars (needs the
``tensorboard`` package: ``pip install "deepqsq[tensorboard]"``); ``train.tensorboard:
true`` turns it on for the command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RunInfo:
    """What a callback learns at the start.

    Attributes:
        config: The resolved :class:`~deepqsq.config.Config`.
        out_dir: The run directory.
        learner: The :class:`~deepqsq.learners.base.Learner` being trained.
        first_episode: The episode training starts with (above 1 after a resume).

    """

    config: Any
    out_dir: Path
    learner: Any
    first_episode: int


class Callback:
    """Base class: every hook does nothing."""

    def on_training_start(self, info: RunInfo) -> None:
        """Training starts (or resumes)."""

    def on_episode_end(self, episode: int, stats: dict[str, np.ndarray], env_steps: np.ndarray) -> None:
        """Episode ``episode`` (counted from 1) ended.

        Args:
            episode: The episode.
            stats: Per-run ``(runs,)`` arrays, one per metric column.
            env_steps: int ``(runs,)``: each run's environment steps so far, this
                episode included (the x-axis of learning curves).

        """

    def on_evaluation(self, episode: int, rows: list[dict[str, Any]]) -> None:
        """A periodic evaluation after ``episode`` added ``rows`` (one per run, the
        ``evaluations.csv`` columns; NaN where a column does not apply).
        """

    def on_training_end(self, summary: dict[str, Any]) -> None:
        """Training and the final evaluation finished; ``summary`` is ``summary.json``."""


class TensorBoardLogger(Callback):
    """Metrics as TensorBoard scalars, against environment steps.

    Per episode, the mean over runs of each metric column as ``train/<column>``;
    per periodic evaluation, the mean over runs of each column as ``eval/<column>``;
    at the end, the summary's scalar entries as ``summary/<key>``. The x-axis is the
    mean environment steps per run so far.

    Args:
        log_dir: Where the event files go (default: ``<run directory>/tensorboard``).

    Raises:
        ImportError: Without the ``tensorboard`` package (the message says how to get it).

    """

    def __init__(self, log_dir: str | Path | None = None) -> None:
        _require_tensorboard()
        self.log_dir = None if log_dir is None else Path(log_dir)
        self.writer = None
        self._step = 0

    def on_training_start(self, info: RunInfo) -> None:
        from torch.utils.tensorboard import SummaryWriter

        log_dir = self.log_dir or Path(info.out_dir) / "tensorboard"
        self.writer = SummaryWriter(log_dir=str(log_dir))

    def on_episode_end(self, episode: int, stats: dict[str, np.ndarray], env_steps: np.ndarray) -> None:
        self._step = int(np.mean(env_steps))
        for name, values in stats.items():
            self.writer.add_scalar(f"train/{name}", float(np.mean(values)), self._step)

    def on_evaluation(self, episode: int, rows: list[dict[str, Any]]) -> None:
        for name in rows[0]:
            values = [r[name] for r in rows if isinstance(r[name], int | float) and np.isfinite(r[name])]
            if values and name not in ("run", "episode"):
                self.writer.add_scalar(f"eval/{name}", float(np.mean(values)), self._step)

    def on_training_end(self, summary: dict[str, Any]) -> None:
        for key, value in summary.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                self.writer.add_scalar(f"summary/{key}", float(value), self._step)
            elif isinstance(value, list) and value and all(isinstance(v, int | float) for v in value):
                self.writer.add_scalar(f"summary/{key}", float(np.mean(value)), self._step)
        self.writer.close()


def _require_tensorboard() -> None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise ImportError(
            'TensorBoard logging needs the tensorboard package: pip install "deepqsq[tensorboard]"'
        ) from None
