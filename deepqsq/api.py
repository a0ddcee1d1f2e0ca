"""Training from Python: :func:`train` runs what ``deepqsq train`` runs and returns it.

>>> import deepqsq
>>> result = deepqsq.train("configs/quickstart.yaml", overrides=["train.runs=2"])  # doctest: +SKIP
>>> result.summary["pmax"], result.metrics["unsafe_visits"].shape               # doctest: +SKIP
(1.0, (2, 300))

The run directory is the same as the command line's (``config.yaml``,
``metrics.csv``, ``summary.json``, plots); ``out=None`` writes it to a fresh
temporary directory, named in :attr:`TrainingResult.out_dir`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from deepqsq.config import Config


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
        runner: The trained learner (``TabularRunner`` or ``DQNRunner``); its
            ``greedy_policy(product, safe)`` and ``state_values()`` are what the
            evaluation used.

    """

    config: Config
    out_dir: Path
    summary: dict[str, Any]
    metrics: dict[str, np.ndarray]
    task: Any
    runner: Any

    def greedy_policy(self, safe: bool = False) -> np.ndarray:
        """float ``(runs, n_product, U)``: each run's greedy policy on the exact product
        (``safe``: by ``Q + beta Q_s``, the rule the agent acts by once exploration
        ends), ready for :func:`deepqsq.policy_satisfaction`.

        Raises:
            ModelError: For environments without an exact model.

        """
        return self.runner.greedy_policy(self.product, safe=safe)

    @property
    def product(self):
        """The exact product of the environment's model and the task (built once)."""
        cached = self.__dict__.get("_product")
        if cached is None:
            from deepqsq.errors import ModelError
            from deepqsq.exact import build_product

            model = getattr(self.runner, "model", None)
            if model is None:
                raise ModelError(f"environment {self.config.env.id!r} has no exact model")
            cached = build_product(model, self.task)
            object.__setattr__(self, "_product", cached)
        return cached


def train(
    config: Config | str | os.PathLike | Mapping[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    overrides: Iterable[str] = (),
    progress: bool = False,
) -> TrainingResult:
    """Train as ``deepqsq train`` does and return the result.

    Args:
        config: A :class:`~deepqsq.config.Config`, the path of a YAML file, a mapping of
            sections (as the YAML would hold), or None for the defaults.
        out: The run directory (None: a new temporary directory).
        overrides: ``section.key=value`` strings, as ``--set`` takes them.
        progress: Show the progress bar.

    Raises:
        ConfigError, FormulaError, EnvError, ModelError: Bad input, named on one line.

    """
    import tempfile

    from deepqsq.config import from_dict, load_config, to_dict
    from deepqsq.config.loader import apply_overrides
    from deepqsq.training.run import prepare
    from deepqsq.training.run import train as run_training
    from deepqsq.training.trainer import METRIC_COLUMNS

    overrides = list(overrides)
    if isinstance(config, Config):
        resolved = from_dict(apply_overrides(to_dict(config), overrides)) if overrides else config
    elif isinstance(config, Mapping):
        resolved = from_dict(apply_overrides(dict(config), overrides))
    else:
        resolved = load_config(config, overrides)
    out_dir = Path(tempfile.mkdtemp(prefix="deepqsq-")) if out is None else Path(out)
    prep = prepare(resolved)
    summary = run_training(prep, out_dir, progress=progress)
    return TrainingResult(
        config=resolved,
        out_dir=out_dir,
        summary=summary,
        metrics=_read_metrics(out_dir / "metrics.csv", resolved, METRIC_COLUMNS),
        task=prep.task,
        runner=prep.runner,
    )


def _read_metrics(path: Path, config: Config, columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    runs, episodes = config.train.runs, config.train.episodes
    out = {}
    for i, name in enumerate(columns):
        if name in ("run", "episode"):
            continue
        m = np.full((runs, episodes), np.nan)
        m[rows[:, 0].astype(int), rows[:, 1].astype(int) - 1] = rows[:, i]
        out[name] = m
    return out
