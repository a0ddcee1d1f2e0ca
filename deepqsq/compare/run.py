"""Run a comparison: every variant x run that is missing, then the aggregates.

Directory layout of ``OUT``::

    spec.yaml                      the spec as given
    runs/<variant>/run-<k>/        a finished run: the trainer's files and task.yaml
    runs/<variant>/run-<k>.failed  why run k failed (removed when it is retried)
    comparison.csv, comparison.md  the aggregates (mean, sd, min, max, 95% CI)
    plots/                         learning curves, unsafe visits, satisfaction, wall time
    .work/                         scratch of runs in flight (cleared at the start)
    .lock                          held while a comparison runs in the directory

A run counts as done when ``runs/<variant>/run-<k>/summary.json`` exists; it appears there
in one rename, after the run finished, so an interrupted or killed run leaves nothing
half-written behind. Running the command again on the same directory executes only
the runs that are missing (never finished, failed or deleted). A run directory made
from another config (the spec was edited) is an error rather than silently mixed in.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from deepqsq.compare.aggregate import aggregate, to_csv, to_markdown
from deepqsq.compare.backends import Backend
from deepqsq.compare.spec import CompareSpec, Task
from deepqsq.errors import ConfigError
from deepqsq.io import write_bytes_atomic, write_text_atomic


@dataclass
class Outcome:
    """What a comparison did."""

    out: Path
    """The comparison directory."""
    total: int
    """Runs in the spec (variants x runs)."""
    skipped: int
    """Runs already done before this invocation."""
    executed: list[str] = field(default_factory=list)
    """Keys (``variant/run-k``) of the runs finished by this invocation."""
    failed: dict[str, str] = field(default_factory=dict)
    """Keys of the runs that failed, with the reason."""
    aggregates: dict[str, Any] = field(default_factory=dict)
    """``{variant: {metric: stats}}`` over the finished runs."""


def _run_dir(out: Path, task: Task) -> Path:
    return out / "runs" / task.slug / f"run-{task.run}"


def _failed_file(out: Path, task: Task) -> Path:
    return out / "runs" / task.slug / f"run-{task.run}.failed"


def prepare_out(out: Path) -> Path:
    """Check that ``out`` can be the comparison directory (one line otherwise)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise ConfigError(f"--out {out}: {probe} is not writable")
    return out


class _Lock:
    """An exclusive lock on ``out/.lock`` (one comparison per directory at a time)."""

    def __init__(self, out: Path) -> None:
        self.path = out / ".lock"
        self.fh = None

    def __enter__(self):
        import fcntl

        self.fh = self.path.open("w")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            raise ConfigError(f"{self.path.parent}: another deepqsq compare is running in this directory") from None
        return self

    def __exit__(self, *exc) -> None:
        self.fh.close()


def _check_existing(out: Path, tasks: list[Task]) -> list[Task]:
    """The tasks still to do; stale partial directories are cleared."""
    todo = []
    for t in tasks:
        d = _run_dir(out, t)
        if (d / "summary.json").exists():
            made = (d / "task.yaml").read_text() if (d / "task.yaml").exists() else None
            if made is not None and made != t.config_yaml:
                raise ConfigError(
                    f"{d} was made from another config than the spec now gives; use another --out or remove it"
                )
            continue
        if d.exists():
            shutil.rmtree(d)
        todo.append(t)
    return todo


def validate(spec: CompareSpec, tasks: list[Task]) -> None:
    """Build run 0 of every variant (env, task, learner): every input problem is
    reported before anything runs.
    """
    import yaml

    from deepqsq.config.loader import from_dict
    from deepqsq.training.run import prepare

    for t in tasks:
        if t.run != 0:
            continue
        try:
            prepare(from_dict(yaml.safe_load(t.config_yaml)))
        except ConfigError as exc:
            raise ConfigError(f"{spec.path}: variant {t.variant!r}: {exc}") from None
        except Exception as exc:  # env or formula errors carry their own types
            from deepqsq.errors import DeepqsqError

            if isinstance(exc, DeepqsqError):
                raise type(exc)(f"{spec.path}: variant {t.variant!r}: {exc}") from None
            raise


def run_comparison(spec: CompareSpec, out: Path, backend: Backend, progress: bool = True, log: bool = False) -> Outcome:
    """Execute the missing runs of ``spec`` into ``out`` and write the aggregates.

    Args:
        spec: The validated spec.
        out: The comparison directory.
        backend: Where the runs execute.
        progress: Show a progress bar (runs done, running, failed).
        log: Print a line per finished or failed run to stderr (for logs without a
            terminal).

    """
    import sys

    tasks = spec.tasks()
    validate(spec, tasks)
    prepare_out(out)
    out.mkdir(parents=True, exist_ok=True)
    with _Lock(out):
        todo = _check_existing(out, tasks)
        write_bytes_atomic(out / "spec.yaml", spec.path.read_bytes())
        outcome = Outcome(out, len(tasks), len(tasks) - len(todo))
        work = out / ".work"
        shutil.rmtree(work, ignore_errors=True)  # what an interrupted invocation left
        for t in todo:
            _failed_file(out, t).unlink(missing_ok=True)
        bar = _bar(len(tasks), outcome.skipped, progress)
        running: set[str] = set()

        def show(event: str = "", task: Task | None = None) -> None:
            if bar is not None:
                bar.set_postfix_str(f"{backend.in_flight} {len(running)}, failed {len(outcome.failed)}")
            if log and task is not None:
                done = outcome.skipped + len(outcome.executed)
                print(
                    f"compare: {task.key} {event} ({done}/{outcome.total} done, {len(outcome.failed)} failed)",
                    file=sys.stderr,
                )

        def started(task: Task) -> None:
            running.add(task.key)
            show()

        def finished(task: Task, files: Path) -> None:
            running.discard(task.key)
            try:
                (files / "task.yaml").write_text(task.config_yaml)
                (files / "checkpoint.pkl").unlink(missing_ok=True)  # a finished run is not resumed; it can be large
                target = _run_dir(out, task)
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(files, target)
            except OSError as exc:  # that run only
                failed(task, f"cannot store the results: {exc}")
                return
            outcome.executed.append(task.key)
            if bar is not None:
                bar.update(1)
            show("finished", task)

        def failed(task: Task, message: str) -> None:
            running.discard(task.key)
            outcome.failed[task.key] = message
            try:
                write_text_atomic(_failed_file(out, task), message + "\n")
            except OSError:
                pass
            show(f"failed: {message}", task)

        try:
            if todo:
                backend.execute(todo, work, started, finished, failed)
        finally:
            if bar is not None:
                bar.close()
        shutil.rmtree(work, ignore_errors=True)
        write_results(spec, out, tasks, outcome)
    return outcome


def _bar(total: int, done: int, progress: bool):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", desc="compare", dynamic_ncols=True, leave=False)


def write_results(spec: CompareSpec, out: Path, tasks: list[Task], outcome: Outcome) -> None:
    """``comparison.csv``, ``comparison.md`` and the plots over the finished runs."""
    from deepqsq.compare.plots import write_plots

    dirs: dict[str, list[Path]] = {v.name: [] for v in spec.variants}
    summaries: dict[str, list[dict]] = {v.name: [] for v in spec.variants}
    failures = []
    for t in tasks:
        d = _run_dir(out, t)
        if (d / "summary.json").exists():
            dirs[t.variant].append(d)
            summaries[t.variant].append(json.loads((d / "summary.json").read_text()))
        elif _failed_file(out, t).exists():
            reason = _failed_file(out, t).read_text().strip()
            failures.append(f"`{t.key}`: {reason}")
        else:
            failures.append(f"`{t.key}`: not run")
    agg = aggregate(summaries)  # a variant without a finished run keeps its row (n = 0)
    outcome.aggregates = agg
    write_text_atomic(out / "comparison.csv", to_csv(agg))
    title = f"Comparison: {spec.path.stem}"
    write_text_atomic(out / "comparison.md", to_markdown(agg, title, spec.description, failures))
    if agg:
        write_plots({v: d for v, d in dirs.items() if d}, {v: s for v, s in summaries.items() if s}, out / "plots")
