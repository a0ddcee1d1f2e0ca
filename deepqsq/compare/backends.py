"""Backends that execute comparison runs: a local process pool, or Ray Core tasks.

A backend takes the runs still to do and reports each one's fate through a callback:
``started(task)``, then ``finished(task, files_dir)`` with the directory holding its
results, or ``failed(task, message)``. Runs are independent: a failed or killed run is
reported and the others go on.

* :class:`LocalBackend`: one worker process per run (``python -m
  deepqsq.compare.worker``), at most ``workers`` at a time (default: the machine's
  cores); with more than one worker each uses one thread, so the runs share the
  cores evenly.
* :class:`RayBackend`: one Ray task per run (``num_cpus=1``, no retries: a run that
  fails is reported, running the command again retries it). ``address`` joins an
  existing cluster; without it a local Ray is started and stopped. The runs' files
  travel back to the driver, so the workers need no shared file system for results
  (an ``explicit:PATH`` or ``prism:PATH`` model must exist at that path on every node).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from deepqsq.compare.spec import Task
from deepqsq.errors import ConfigError, one_line

Started = Callable[[Task], None]
Finished = Callable[[Task, Path], None]
Failed = Callable[[Task, str], None]

SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


class Backend(Protocol):
    """Executes runs (see the module docstring)."""

    name: str
    in_flight: str
    """What the progress bar calls the runs handed out and not yet back."""

    def start(self) -> None:
        """Get ready (connect to a cluster); bad settings raise ``ConfigError``."""
        ...

    def stop(self) -> None:
        """Release what :meth:`start` acquired."""
        ...

    def execute(self, tasks: list[Task], work: Path, started: Started, finished: Finished, failed: Failed) -> None:
        """Run every task; ``work`` is a scratch directory (one subdirectory per task)."""
        ...


def default_workers() -> int:
    """The machine's usable cores."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def worker_command(config_path: Path, out_dir: Path) -> list[str]:
    """The command line of one local worker."""
    return [sys.executable, "-m", "deepqsq.compare.worker", str(config_path), str(out_dir)]


class LocalBackend:
    """At most ``workers`` worker processes at a time, one per run."""

    name = "local"
    in_flight = "running"

    def __init__(self, workers: int | None = None, poll: float = 0.1) -> None:
        self.workers = max(1, workers or default_workers())
        self.poll = poll

    def start(self) -> None:
        """Nothing to do."""

    def stop(self) -> None:
        """Nothing to do."""

    def execute(self, tasks: list[Task], work: Path, started: Started, finished: Finished, failed: Failed) -> None:
        pending = list(tasks)
        running: dict[subprocess.Popen, tuple[Task, Path]] = {}
        env = {**os.environ, **SINGLE_THREAD} if self.workers > 1 else dict(os.environ)
        try:
            while pending or running:
                while pending and len(running) < self.workers:
                    task = pending.pop(0)
                    scratch = work / task.key.replace("/", "--")
                    shutil.rmtree(scratch, ignore_errors=True)
                    scratch.mkdir(parents=True)
                    (scratch / "task.yaml").write_text(task.config_yaml)
                    err = (scratch / "stderr.txt").open("wb")
                    proc = subprocess.Popen(
                        worker_command(scratch / "task.yaml", scratch / "run"),
                        stdout=subprocess.DEVNULL,
                        stderr=err,
                        env=env,
                    )
                    err.close()
                    running[proc] = (task, scratch)
                    started(task)
                time.sleep(self.poll)
                for proc in [p for p in running if p.poll() is not None]:
                    task, scratch = running.pop(proc)
                    if proc.returncode == 0:
                        finished(task, scratch / "run")
                    else:
                        failed(task, _failure(proc.returncode, scratch / "stderr.txt"))
        finally:
            for proc in running:
                proc.terminate()
            for proc in running:
                proc.wait()


def _failure(code: int, stderr: Path) -> str:
    lines = [ln for ln in stderr.read_text(errors="replace").splitlines() if ln.strip()] if stderr.exists() else []
    if code < 0:
        return f"killed by signal {-code}"
    return lines[-1] if lines else f"exit status {code}"


class RayBackend:
    """One Ray task per run (see the module docstring)."""

    name = "ray"
    in_flight = "submitted"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        self.address = address
        self.workers = workers
        self._own = False

    def start(self) -> None:
        """Import Ray and connect (``address``) or start a local Ray; one-line errors."""
        try:
            import ray
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'deepqsq[ray]'") from None
        if ray.is_initialized():
            return
        options = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        try:
            if self.address:
                ray.init(address=self.address, **options)
            else:
                ray.init(num_cpus=self.workers or default_workers(), **options)
        except (ValueError, ConnectionError, RuntimeError) as exc:
            where = f"--address {self.address}" if self.address else "a local Ray"
            raise ConfigError(f"--backend ray: cannot start {where}: {one_line(exc)}") from None
        self._own = True

    def stop(self) -> None:
        """Shut down the Ray this backend started (a joined cluster keeps running)."""
        if self._own:
            import ray

            ray.shutdown()
            self._own = False

    def execute(self, tasks: list[Task], work: Path, started: Started, finished: Finished, failed: Failed) -> None:
        import ray

        from deepqsq.compare.worker import execute_to_files

        started_here = not ray.is_initialized()
        if started_here:
            self.start()
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(execute_to_files).options(
                runtime_env={"env_vars": SINGLE_THREAD}
            )
            refs = {}
            for task in tasks:
                refs[remote.remote(task.config_yaml)] = task
                started(task)
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                for ref in done:
                    task = refs.pop(ref)
                    try:
                        files = ray.get(ref)
                    except Exception as exc:  # a failed run or a lost worker: that run only
                        failed(task, _ray_failure(exc))
                        continue
                    out = work / task.key.replace("/", "--") / "run"
                    shutil.rmtree(out, ignore_errors=True)
                    for rel, data in files.items():
                        target = out / rel
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(data)
                    finished(task, out)
        finally:
            if started_here:
                self.stop()


def _ray_failure(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)
    if cause is not None:
        return f"{type(cause).__name__}: {one_line(cause)}"
    return one_line(str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__)


def make_backend(name: str, address: str | None = None, workers: int | None = None) -> Backend:
    """The backend called ``name`` (``local`` or ``ray``)."""
    if name == "local":
        if address:
            raise ConfigError("--address is for --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'deepqsq[ray]'") from None
        return RayBackend(address, workers)
    raise ConfigError(f"unknown backend {name!r} (local or ray)")
