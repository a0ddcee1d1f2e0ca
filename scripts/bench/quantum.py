"""Benchmark: quantum action selections per second, circuit against exact tables.

Run: python scripts/bench/quantum.py [--circuit 300] [--batch 1000000]

Side by side in one run, 4 actions (2 qubits), p_gate = p_meas = 0.05:

* circuit: one seeded single-shot AerSimulator run per selection (``CircuitSampler``);
* exact, single: one selection per call from the cached exact table (the selector's
  compiled ``select_batch`` on one row);
* exact, batched: ``select_batch`` over many rows at once (what training does inside
  its kernel).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from deepqsq.explore.schedules import Schedule
from deepqsq.explore.selectors import QUANTUM, select_batch
from deepqsq.quantum import CircuitSampler
from deepqsq.quantum.selector import QuantumSelector


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--circuit", type=int, default=300, help="circuit selections to time")
    ap.add_argument("--single", type=int, default=100_000, help="exact single selections to time")
    ap.add_argument("--batch", type=int, default=1_000_000, help="rows of the batched exact selection")
    args = ap.parse_args()
    p = 0.05
    rng = np.random.default_rng(0)
    sampler = CircuitSampler(p, p)
    sampler.select(4, 0, rng)  # transpile once
    t0 = time.perf_counter()
    for _ in range(args.circuit):
        sampler.select(4, 0, rng)
    circuit = args.circuit / (time.perf_counter() - t0)
    table = QuantumSelector(Schedule("constant", p)).table(p, 4)
    scores = np.array([[1.0, 0.0, 0.0, 0.0]])
    mask = np.ones((1, 4), dtype=bool)
    u = rng.random((args.single, 1, 2))
    select_batch(QUANTUM, p, scores, mask, u[0], table)
    t0 = time.perf_counter()
    for i in range(args.single):
        select_batch(QUANTUM, p, scores, mask, u[i], table)
    single = args.single / (time.perf_counter() - t0)
    big_scores = np.tile(scores, (args.batch, 1))
    big_mask = np.ones((args.batch, 4), dtype=bool)
    big_u = rng.random((args.batch, 2))
    t0 = time.perf_counter()
    picks = select_batch(QUANTUM, p, big_scores, big_mask, big_u, table)
    batched = args.batch / (time.perf_counter() - t0)
    print(f"4 actions, p_gate = p_meas = {p}; P(marked) from the batch: {np.mean(picks == 0):.4f}")
    print(f"circuit, one single-shot run per selection: {circuit:>14,.0f} selections/s")
    print(f"exact table, one selection per call:        {single:>14,.0f} selections/s  (x{single / circuit:,.0f})")
    print(
        f"exact table, batched ({args.batch:,} rows):      {batched:>14,.0f} selections/s  (x{batched / circuit:,.0f})"
    )


if __name__ == "__main__":
    main()
