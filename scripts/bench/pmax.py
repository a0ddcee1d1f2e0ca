"""Benchmark: exact Pmax on slippery grids up to 100 x 100, and per-step product overhead.

Run: python scripts/bench/pmax.py [--sizes 10 20 50 100] [--steps 20000]

Prints, per grid size and dynamics, the product size and the time to build the
product and to solve it; then env steps per second of the raw grid env, the product
wrapper around it (ratio = wrapper overhead) and the batched product.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from deepqsq.exact import build_product, pmax
from deepqsq.exact.evaluate import PmaxZeroWarning
from deepqsq.product import ProductEnv, ProductVectorEnv, Task
from envs.grid.env import GridWorldEnv
from envs.grid.generate import random_layout
from envs.grid.paper import PHI2, slippery_grid

warnings.simplefilter("ignore", PmaxZeroWarning)


def bench_pmax(sizes: list[int]) -> None:
    task = Task(PHI2)
    print(f"task {PHI2}: LDGBA {task.ldgba.n_states} states, E-LDGBA {task.automaton.n_states} states")
    header = ("grid", "dynamics", "states", "product", "choices", "build s", "solve s", "Pmax")
    widths = (9, 12, 7, 8, 8, 8, 8, 8)
    print(" ".join(f"{h:>{w}}" for h, w in zip(header, widths)))
    for n in sizes:
        layout = random_layout(n, n, seed=n)
        for dyn, p in (("uniform", 0.15), ("sideways", 0.85)):
            model = GridWorldEnv(layout, dyn, p).model
            t0 = time.perf_counter()
            prod = build_product(model, task)
            t1 = time.perf_counter()
            res = pmax(model, task, product=prod, warn=False)
            t2 = time.perf_counter()
            print(
                f"{n:>4} x{n:<4} {dyn + f' {p}':>12} {model.n_states:>7} {prod.n_states:>8} {prod.n_choices:>8} "
                f"{t1 - t0:>8.3f} {t2 - t1:>8.3f} {res.pmax:>8.4f}"
            )


def bench_steps(steps: int) -> None:
    env = slippery_grid()
    prod = ProductEnv(slippery_grid(), PHI2)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 4, size=steps)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        env.step(int(a))
    raw = steps / (time.perf_counter() - t0)
    prod.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        prod.step(int(a))
    wrapped = steps / (time.perf_counter() - t0)
    print(f"\nsingle env steps/s: raw grid {raw:,.0f}, product wrapper {wrapped:,.0f} (overhead x{raw / wrapped:.2f})")
    task = Task(PHI2)
    for n in (1, 10, 100, 1000):
        batch = ProductVectorEnv(env, task, n)
        batch.reset(seed=0)
        k = max(200, steps // n)
        acts = rng.integers(0, 4, size=(k, n))
        t0 = time.perf_counter()
        for a in acts:
            batch.step(a)
        rate = k * n / (time.perf_counter() - t0)
        print(f"ProductVectorEnv, {n:>4} rows: {rate:>12,.0f} env steps/s  (x{rate / wrapped:.1f} the wrapper)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 50, 100])
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    bench_pmax(args.sizes)
    bench_steps(args.steps)


if __name__ == "__main__":
    main()
