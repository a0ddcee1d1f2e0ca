"""The compile notice and the threaded run blocks (deepqsq.jit)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from deepqsq.jit import compile_notice, over_runs
from deepqsq.learners.tabular import rate


def test_notice_on_a_compile_only(capsys):
    fresh = njit(rate.py_func)  # a new dispatcher of a deepqsq function: nothing compiled, no cache
    with compile_notice("the test kernels", 3):
        assert fresh(4, 0, 0.5) == 0.25
        fresh(2, 0, 0.5)  # compiled already: no second line
    err = capsys.readouterr().err
    assert err == "deepqsq: compiling the test kernels (first run only, about 3 s)...\n"
    with compile_notice("the test kernels", 3):
        fresh(8, 0, 0.5)
    assert capsys.readouterr().err == ""


def test_no_notice_for_other_code(capsys):
    with compile_notice("the test kernels", 3):
        njit(lambda x: x + 1)(1)
    assert capsys.readouterr().err == ""


@njit(nogil=True)
def _mark(lo, hi, out):
    for r in range(lo, hi):
        out[r] += r + 1


@pytest.mark.parametrize("runs", [1, 2, 3, 7])
def test_blocks_cover_every_run_once(runs):
    out = np.zeros(runs, dtype=np.int64)
    over_runs(_mark, runs, out)
    assert out.tolist() == list(range(1, runs + 1))


def test_a_block_error_is_raised():
    def kernel(lo, hi):
        if lo > 0:
            raise ValueError(f"block {lo}")

    import numba

    if numba.get_num_threads() < 2:
        pytest.skip("one thread: a single block")
    with pytest.raises(ValueError, match="block"):
        over_runs(kernel, 4)
