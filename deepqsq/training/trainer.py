"""The trainer: episodes, progress, checkpoints, interruption, outputs.

The trainer knows nothing about tables or networks: it drives a
:class:`~deepqsq.learners.base.Learner` (tabular Algorithm 1 in
:mod:`deepqsq.learners.algorithm1`, the DQN learner in :mod:`deepqsq.deep.runner`) through episodes
of ``steps_per_episode`` product steps, in chunks so that Ctrl-C is answered within
a fraction of a second. Per episode it collects one metrics row per run.

Run directory (written atomically):

* ``config.yaml``: the resolved configuration;
* ``metrics.csv``: one row per run and episode;
* ``summary.json``: totals and exact evaluation (see :mod:`deepqsq.training.evaluation`);
* ``checkpoint.pkl``: everything needed to continue (on Ctrl-C, every
  ``checkpoint_every`` episodes, and at the end);
* ``plots/*.png``: the figures (see :mod:`deepqsq.training.plots`).

``deepqsq train --resume DIR`` continues from the checkpoint and ends with the same
results as an uninterrupted run with the same seed.
"""

from __future__ import annotations

import pickle
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from deepqsq.errors import ConfigError
from deepqsq.io import csv_text, write_bytes_atomic, write_text_atomic
from deepqsq.learners.base import Learner
from deepqsq.training.callbacks import Callback, RunInfo

CHUNK = 2048
"""Steps per call into the runner (bounds the reaction time to Ctrl-C)."""

CHECKPOINT_VERSION = 5
"""2: metrics rows gained the ``copies`` column; 3: progress keeps each run's env steps."""
METRIC_COLUMNS = (
    "run",
    "episode",
    "copies",
    "return",
    "discounted_return",
    "steps",
    "env_steps",
    "unsafe_visits",
    "rounds",
    "accepting",
    "violated",
    "violation_steps",
    "value_start",
    "explore",
)


EPISODE_COLUMNS = ("run", "block", "index", "steps", "env_steps", "reward", "outcome", "env_steps_total")
"""``episodes.csv`` (``train.autoreset``): each finished episode of each run: the
training episode (block of ``steps_per_episode`` steps) it ended in, its index in the
run, its product and env steps, its reward (Eq. 11, the product's), how it ended
(``done``: the task done; ``failed``: another terminal step; ``cut``: at
``train.max_episode_steps``), and the run's env steps at its end."""


def column(rows: list[list[Any]], name: str) -> np.ndarray:
    """One metrics column (by its name in ``METRIC_COLUMNS``) as a float array."""
    i = METRIC_COLUMNS.index(name)
    return np.array([row[i] for row in rows], dtype=float)


@dataclass
class Progress:
    """Where training stands (saved in checkpoints)."""

    episode: int = 1
    step: int = 0
    rows: list[list[Any]] = field(default_factory=list)
    wall_time: float = 0.0
    done: bool = False
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    """Rows written by periodic evaluation (``evaluations.csv``)."""
    env_steps: list[int] = field(default_factory=list)
    """Each run's environment steps in the finished episodes."""
    episode_log: list[list[Any]] = field(default_factory=list)
    """Rows of ``episodes.csv`` (``train.autoreset``: every finished episode of every run)."""
    log_totals: dict[int, tuple[int, int]] = field(default_factory=dict)
    """Per run: episodes logged so far and their env steps."""


class Interrupted(Exception):
    """Training stopped by Ctrl-C after writing a checkpoint."""


class Trainer:
    """Drive a runner through ``episodes`` episodes.

    Args:
        runner: The runs.
        episodes: Episodes per run.
        steps_per_episode: Product steps per episode.
        out_dir: The run directory.
        config_text: The resolved configuration (written as ``config.yaml``).
        checkpoint_every: Episodes between checkpoints (0: only on Ctrl-C and at the end).
        progress: Show a progress bar.
        callbacks: Called at the start, after each episode, after each periodic
            evaluation and (by :func:`deepqsq.training.run.train`) at the end
            (:mod:`deepqsq.training.callbacks`); their time is not counted in the wall time.
        evaluate: Periodic evaluation: called with the episode number after every
            ``eval_every``-th episode and the last, returns one row per run; the rows,
            with the run's env steps so far, go to ``evaluations.csv`` (columns
            ``evaluation_columns``) and travel in the checkpoint.
        eval_every: Episodes between periodic evaluations (0: none).
        evaluation_columns: The columns of ``evaluations.csv``.
        info: What :meth:`Callback.on_training_start` receives (config, learner, ...).
        checkpoints: Write ``checkpoint.pkl`` (False: a model of :mod:`deepqsq.agents`,
            which is saved by its own ``save``; Ctrl-C then just stops).

    """

    def __init__(
        self,
        runner: Learner,
        episodes: int,
        steps_per_episode: int,
        out_dir: str | Path,
        config_text: str,
        checkpoint_every: int = 0,
        progress: bool = True,
        callbacks: Sequence[Callback] = (),
        evaluate: Callable[[int], list[dict[str, Any]]] | None = None,
        eval_every: int = 0,
        evaluation_columns: Sequence[str] = (),
        info: RunInfo | None = None,
        checkpoints: bool = True,
    ) -> None:
        self.runner = runner
        self.episodes = episodes
        self.steps = steps_per_episode
        self.out = Path(out_dir)
        self.config_text = config_text
        self.checkpoint_every = checkpoint_every
        self.show_progress = progress
        self.callbacks = list(callbacks)
        self.evaluate = evaluate
        self.eval_every = eval_every
        self.evaluation_columns = tuple(evaluation_columns)
        self.info = info
        self.checkpoints = checkpoints
        self.progress = Progress()
        self._stop = False

    # ----------------------------------------------------------- files
    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoint.pkl"

    def write_checkpoint(self) -> None:
        """Atomically pickle the runner and the progress (unless ``checkpoints`` is off)."""
        if not self.checkpoints:
            return
        blob = {
            "version": CHECKPOINT_VERSION,
            "config": self.config_text,
            "progress": self.progress,
            "runner": self.runner.state_dict(),
        }
        write_bytes_atomic(self.checkpoint_path, pickle.dumps(blob, protocol=pickle.HIGHEST_PROTOCOL))

    def write_metrics(self) -> None:
        """Atomically write ``metrics.csv`` with the rows so far (and ``episodes.csv``
        when the runner logs its episodes, ``train.autoreset``).
        """
        write_text_atomic(self.out / "metrics.csv", csv_text(METRIC_COLUMNS, self.progress.rows))
        if getattr(getattr(self.runner, "autoreset", None), "on", False):
            rows = sorted(self.progress.episode_log, key=lambda row: (row[0], row[2]))  # by run, then index
            write_text_atomic(self.out / "episodes.csv", csv_text(EPISODE_COLUMNS, rows))

    def _collect_episode_log(self) -> None:
        """Append the runner's finished sub-episodes to ``episodes.csv``'s rows."""
        take = getattr(self.runner, "episode_log", None)
        if take is None:
            return
        p = self.progress
        for run, steps, env_steps, reward, outcome in take():
            count, total = p.log_totals.get(run, (0, 0))
            total += env_steps
            p.episode_log.append([run, p.episode, count, steps, env_steps, reward, outcome, total])
            p.log_totals[run] = (count + 1, total)

    @staticmethod
    def read_checkpoint(out_dir: str | Path) -> dict:
        """Load a checkpoint written by :meth:`write_checkpoint`.

        Raises:
            ConfigError: If the directory has no readable checkpoint.

        """
        path = Path(out_dir) / "checkpoint.pkl"
        try:
            with open(path, "rb") as fh:
                blob = pickle.load(fh)
        except FileNotFoundError:
            raise ConfigError(f"{out_dir}: no checkpoint.pkl to resume from") from None
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
            raise ConfigError(f"{path}: unreadable checkpoint ({type(exc).__name__})") from None
        if not isinstance(blob, dict) or blob.get("version") != CHECKPOINT_VERSION:
            raise ConfigError(f"{path}: not a deepqsq checkpoint of version {CHECKPOINT_VERSION}")
        return blob

    def restore(self, blob: dict) -> None:
        """Continue from a checkpoint."""
        self.runner.load_state_dict(blob["runner"])
        self.progress = blob["progress"]

    # -------------------------------------------------------- training
    def _handle_sigint(self, signum, frame) -> None:
        if self._stop:  # second Ctrl-C: give up at once
            raise KeyboardInterrupt
        self._stop = True

    def run(self) -> Progress:
        """Train to the end, or until Ctrl-C (then raise :class:`Interrupted`)."""
        previous = signal.getsignal(signal.SIGINT)
        try:
            signal.signal(signal.SIGINT, self._handle_sigint)
        except ValueError:  # not in the main thread
            previous = None
        self.out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.out / "config.yaml", self.config_text)
        self.runner.warm_up()  # compile before the clock starts
        if self.info is not None:
            for cb in self.callbacks:
                cb.on_training_start(self.info)
        bar = self._bar()
        try:
            self._loop(bar)
        finally:
            if bar is not None:
                bar.close()
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        return self.progress

    def _bar(self):
        if not self.show_progress:
            return None
        from tqdm import tqdm

        done = self.progress.episode - 1
        return tqdm(total=self.episodes, initial=done, unit="ep", desc="train", dynamic_ncols=True, leave=False)

    def _after_episode(self, episode: int, stats: dict[str, np.ndarray]) -> None:
        p = self.progress
        env_steps = np.array(p.env_steps)
        for cb in self.callbacks:
            cb.on_episode_end(episode, stats, env_steps)
        if self.evaluate is None or not self.eval_every or (episode % self.eval_every and episode != self.episodes):
            return
        rows = [
            {"run": r, "episode": episode, "env_steps": p.env_steps[r], **values}
            for r, values in enumerate(self.evaluate(episode))
        ]
        p.evaluations.extend(rows)
        write_text_atomic(
            self.out / "evaluations.csv",
            csv_text(self.evaluation_columns, ([row[c] for c in self.evaluation_columns] for row in p.evaluations)),
        )
        for cb in self.callbacks:
            cb.on_evaluation(episode, rows)

    def _loop(self, bar) -> None:
        p = self.progress
        started = time.perf_counter()
        base = p.wall_time
        while p.episode <= self.episodes:
            if p.step == 0:
                self.runner.begin_episode(p.episode)
            while p.step < self.steps:
                n = min(CHUNK, self.steps - p.step)
                self.runner.advance(n)
                p.step += n
                if self._stop:
                    p.wall_time = base + time.perf_counter() - started
                    self.write_checkpoint()
                    self.write_metrics()
                    raise Interrupted(p.episode)
            stats = self.runner.end_episode()
            self._collect_episode_log()
            for r in range(self.runner.runs):
                p.rows.append([r, p.episode, *(stats[c][r] for c in METRIC_COLUMNS[2:])])
            if not p.env_steps:
                p.env_steps = [0] * self.runner.runs
            p.env_steps = [int(a + b) for a, b in zip(p.env_steps, stats["env_steps"], strict=True)]
            t_hook = time.perf_counter()
            self._after_episode(p.episode, stats)
            started += time.perf_counter() - t_hook  # evaluation and callbacks are not training time
            if bar is not None:
                bar.update(1)
                bar.set_postfix(
                    unsafe=f"{np.mean(stats['unsafe_visits']):.1f}", V0=f"{np.mean(stats['value_start']):.3f}"
                )
            p.episode += 1
            p.step = 0
            if self.checkpoint_every and (p.episode - 1) % self.checkpoint_every == 0:
                p.wall_time = base + time.perf_counter() - started
                self.write_checkpoint()
                self.write_metrics()
        p.wall_time = base + time.perf_counter() - started
        p.done = True
        self.write_metrics()
        self.write_checkpoint()
