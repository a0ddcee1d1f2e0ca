"""Running the compiled (numba) kernels: one line while they compile, runs in threads.

numba compiles a kernel the first time it is called with given argument types and keeps
the machine code on disk (``cache=True``: next to the module, in ``__pycache__``, or in
a user-wide cache directory when the installation is read-only; ``NUMBA_CACHE_DIR``
chooses another place). :func:`compile_notice` prints one line to stderr when a kernel
of deepqsq is really compiled inside it (a cache miss), so a first run is not silent;
a run that finds its kernels in the cache prints nothing.

:func:`over_runs` calls a kernel that advances a block of runs, ``kernel(lo, hi, ...)``,
over all runs in parallel threads (the kernels are compiled with ``nogil=True``).
Threads instead of numba's ``parallel=True`` keep the compile short: a parallel loop
over the whole training step compiled about four times slower than the step itself.
The number of threads is numba's (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``).
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()


def _forget_pool() -> None:
    """After a fork the child has none of the parent's threads: start a new pool there."""
    global _pool, _pool_size
    _pool, _pool_size = None, 0


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


@contextmanager
def compile_notice(what: str, seconds: int) -> Iterator[None]:
    """Print ``deepqsq: compiling <what> (first run only, about <seconds> s)...`` to
    stderr once, when a deepqsq kernel starts compiling inside the block.

    Args:
        what: The kernels, e.g. ``"the tabular kernels"``.
        seconds: The usual compile time on a laptop-class CPU.

    """
    from numba.core import event

    class _Notice(event.Listener):
        printed = False

        def on_start(self, ev: event.Event) -> None:
            dispatcher = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if not self.printed and module.startswith("deepqsq"):
                self.printed = True
                print(f"deepqsq: compiling {what} (first run only, about {seconds} s)...", file=sys.stderr, flush=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", _Notice()):
        yield


def threads() -> int:
    """The number of threads numba may use (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``)."""
    import numba

    return max(1, int(numba.get_num_threads()))


def _executor(workers: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size < workers:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool, _pool_size = ThreadPoolExecutor(workers, thread_name_prefix="deepqsq-runs"), workers
        return _pool


def over_runs(kernel: Callable[..., None], runs: int, *args: object) -> None:
    """``kernel(lo, hi, *args)`` for contiguous blocks ``[lo, hi)`` covering ``range(runs)``,
    the blocks in parallel threads (at most :func:`threads`), the first in the caller's.

    The kernel must release the GIL (``nogil=True``) and let runs ``lo`` to ``hi - 1``
    touch only their own rows: then the result is the same as one call over all runs.
    Returns when every block is done; the first error raised by a block is raised here.
    """
    k = min(runs, threads())
    if k <= 1:
        kernel(0, runs, *args)
        return
    bounds = [runs * i // k for i in range(k + 1)]
    pool = _executor(k - 1)
    futures: list[Future] = [pool.submit(kernel, bounds[i], bounds[i + 1], *args) for i in range(1, k)]
    try:
        kernel(bounds[0], bounds[1], *args)
    finally:
        for f in futures:
            f.exception()  # wait for every block before anything is raised
    for f in futures:
        f.result()
