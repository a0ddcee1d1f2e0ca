"""Training from Python: :func:`train` runs what ``deepqsq train`` runs and returns it.

>>> import deepqsq
>>> result = deepqsq.train("configs/quickstart.yaml", overrides=["train.runs=2"])  # doctest: +SKIP
>>> result.summary["pmax"], result.metrics["unsafe_visits"].shape                  # doctest: +SKIP
(1.0, (2, 300))
>>> result.policy(safe=True).shape         # every run's greedy policy on the product  # doctest: +SKIP
>>> again = deepqsq.TrainingResult.load(result.out_dir)                            # doctest: +SKIP

The run directory is the same as the command line's (``config.yaml``,
``metrics.csv``, ``summary.json``, ``checkpoint.pkl``, plots); ``out=None`` writes it
to a fresh temporary directory, named in :attr:`TrainingResult.out_dir`.
Callbacks (:mod:`deepqsq.training.callbacks`) see every episode and evaluation;
:class:`~deepqsq.training.callbacks.TensorBoardLogger` logs to TensorBoard.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from deepqsq.config import Config

RUN_FILES = ("config.yaml", "metrics.csv", "summary.json", "checkpoint.pkl", "evaluations.csv")
"""The files :meth:`TrainingResult.save` copies (plots and logs stay where they are)."""


@dataclass(frozen=True, eq=False)
class TrainingResult:
    """What a training run produced.

    Attributes:
        config: The resolved configuration.
        out_dir: The run directory.
        summary: The contents of ``summary.json`` (totals, exact or Monte Carlo
            evaluation, wall time; docs/training.md "Outputs").
        metrics: Each ``metrics.csv`` column (but ``run`` and ``episode``) as a float
            array ``(runs, episodes)``.
        task: The compiled task (:class:`~deepqsq.product.Task`).
        learner: The trained :class:`~deepqsq.learners.base.Learner`
            (``TabularRunner`` or ``DQNRunner``).

    """

    config: Config
    out_dir: Path
    summary: dict[str, Any]
    metrics: dict[str, np.ndarray]
    task: Any
    learner: Any

    def policy(self, safe: bool = False) -> np.ndarray:
        """float ``(runs, n_product, U)``: each run's greedy policy on the exact product
        (:attr:`product`), ties split as the agent splits them; ``safe``: by Eq. 25
        ``Q + beta Q_s``, the rule the agent acts by once exploration ends. Ready for
        :func:`deepqsq.policy_satisfaction`.

        Raises:
            ModelError: For environments without an exact model.

        """
        from deepqsq.learners.evaluation import greedy_policy

        return greedy_policy(self.learner, self.product, safe=safe)

    def values(self) -> np.ndarray:
        """float ``(runs, S, E)``: the learned ``max_u Q((s, e), u)`` per model state and
        E-LDGBA state (environments with an exact model).
        """
        from deepqsq.learners.evaluation import state_values

        self._require_model()
        return state_values(self.learner)

    @property
    def product(self):
        """The exact product of the environment's model and the task (built once)."""
        cached = self.__dict__.get("_product")
        if cached is None:
            from deepqsq.exact import build_product

            cached = build_product(self._require_model(), self.task)
            object.__setattr__(self, "_product", cached)
        return cached

    def _require_model(self):
        if self.learner.model is None:
            from deepqsq.errors import ModelError

            raise ModelError(f"environment {self.config.env.id!r} has no exact model")
        return self.learner.model

    def save(self, path: str | os.PathLike) -> Path:
        """Copy the run (configuration, metrics, summary, checkpoint) to ``path``, a
        directory :meth:`load` reads; returns it. Saving to :attr:`out_dir` is a no-op.
        """
        dest = Path(path)
        if dest.resolve() == self.out_dir.resolve():
            return dest
        dest.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            if (self.out_dir / name).exists():
                shutil.copy2(self.out_dir / name, dest / name)
        return dest

    @classmethod
    def load(cls, path: str | os.PathLike) -> TrainingResult:
        """A finished run directory (written by :func:`train` or ``deepqsq train``) with
        its learner restored from ``checkpoint.pkl``.

        Raises:
            ConfigError: Without a readable checkpoint, or for an unfinished run.

        """
        import json

        from deepqsq.errors import ConfigError
        from deepqsq.training.run import config_from_checkpoint, prepare
        from deepqsq.training.trainer import Trainer

        out_dir = Path(path)
        blob = Trainer.read_checkpoint(out_dir)
        if not blob["progress"].done:
            raise ConfigError(f"{out_dir}: the run is not finished (resume it with deepqsq train --resume)")
        config = config_from_checkpoint(blob)
        prep = prepare(config)
        prep.runner.load_state_dict(blob["runner"])
        summary = json.loads((out_dir / "summary.json").read_text())
        return cls(config, out_dir, summary, _read_metrics(out_dir / "metrics.csv", config), prep.task, prep.runner)


def train(
    config: Config | str | os.PathLike | Mapping[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    overrides: Iterable[str] = (),
    callbacks: Sequence[Any] = (),
    progress: bool = False,
) -> TrainingResult:
    """Train as ``deepqsq train`` does and return the result.

    Args:
        config: A :class:`~deepqsq.config.Config`, the path of a YAML file, a mapping of
            sections (as the YAML would hold), or None for the defaults.
        out: The run directory (None: a new temporary directory).
        overrides: ``section.key=value`` strings, as ``--set`` takes them.
        callbacks: :class:`~deepqsq.training.callbacks.Callback` objects (e.g.
            :class:`~deepqsq.training.callbacks.TensorBoardLogger`).
        progress: Show the progress bar.

    Raises:
        ConfigError, FormulaError, EnvError, ModelError: Bad input, named on one line.

    """
    import tempfile

    from deepqsq.config import from_dict, load_config, to_dict
    from deepqsq.config.loader import apply_overrides
    from deepqsq.training.run import prepare
    from deepqsq.training.run import train as run_training

    overrides = list(overrides)
    if isinstance(config, Config):
        resolved = from_dict(apply_overrides(to_dict(config), overrides))  # validated, as a YAML file is
    elif isinstance(config, Mapping):
        resolved = from_dict(apply_overrides(dict(config), overrides))
    else:
        resolved = load_config(config, overrides)
    out_dir = Path(tempfile.mkdtemp(prefix="deepqsq-")) if out is None else Path(out)
    prep = prepare(resolved)
    summary = run_training(prep, out_dir, progress=progress, callbacks=callbacks)
    return TrainingResult(
        config=resolved,
        out_dir=out_dir,
        summary=summary,
        metrics=_read_metrics(out_dir / "metrics.csv", resolved),
        task=prep.task,
        learner=prep.runner,
    )


def _read_metrics(path: Path, config: Config) -> dict[str, np.ndarray]:
    from deepqsq.training.trainer import METRIC_COLUMNS

    rows = np.genfromtxt(path, delimiter=",", skip_header=1, ndmin=2)
    runs, episodes = config.train.runs, config.train.episodes
    out = {}
    for i, name in enumerate(METRIC_COLUMNS):
        if name in ("run", "episode"):
            continue
        m = np.full((runs, episodes), np.nan)
        m[rows[:, 0].astype(int), rows[:, 1].astype(int) - 1] = rows[:, i]
        out[name] = m
    return out
