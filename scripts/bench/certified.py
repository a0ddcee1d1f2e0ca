"""Benchmark: certified precision and time of ``pmax`` on the hard frozen lakes.

Run: python scripts/bench/certified.py [--set test|generated|random|recurrence|all]
[--max-seconds S] [--json FILE]

The cases are those of ``tests/test_exact_large.py`` (imported from there, so the two
cannot drift apart):

* ``test``: ``TRAP_CASES``, random lakes with absorbing holes and sideways slips 7/8,
  task ``TRAP_TASK`` (three goals, two kinds of trap);
* ``generated``: ``GENERATED_LAKES``, ``random_lake(n, n, seed, hole_fraction=0.12)``
  for n in 20..50 and seeds 0-2 (those not in ``test``);
* ``random``: the seeded random trap-task lakes of 12 to 100 cells a side;
* ``recurrence``: the seeded random lakes with the three recurrence tasks;
* ``corner``: the corner lakes of 6 to 50 cells a side as PRISM programs with intended
  moves 1/3 and 7/8 (needs the ``prism`` extra).

Prints per case the product size, Pmax from the start, the guaranteed precision
(goal: 1e-9), the method that decided it, the seconds of ``pmax`` (product included)
and of the returned policy's own certified evaluation, and at the end how many
cases reached 1e-9 within 60 s.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

import test_exact_large as cases  # noqa: E402

from deepqsq.exact import build_product, pmax, policy_satisfaction  # noqa: E402
from deepqsq.product import Task  # noqa: E402
from envs.grid.lake import TRAP_TASK  # noqa: E402

CORNER_SIZES = (6, 10, 15, 20, 30, 50)


def selected(which: str) -> list[tuple]:
    out = []
    if which in ("test", "all"):
        out += [("test", n, s, h, TRAP_TASK) for n, s, h in cases.TRAP_CASES]
    if which in ("generated", "all"):
        out += [("generated", n, s, h, TRAP_TASK) for n, s, h in cases.GENERATED_LAKES]
    if which in ("random", "all"):
        out += [("random", n, s, h, TRAP_TASK) for n, s, h in cases.random_cases(10, [12, 25, 40, 60, 100], seed=10)]
    if which in ("recurrence", "all"):
        rec = cases.random_cases(12, [10, 20, 50, 100], seed=11)
        out += [("recurrence", n, s, h, f) for n, s, h in rec for f in cases.RECURRENCE]
    if which in ("corner", "all"):
        out += [("corner", n, p1, None, TRAP_TASK) for p1 in ("1/3", "7/8") for n in CORNER_SIZES]
    return out


def load(group: str, n: int, seed, holes, folder: Path):
    """The model of a case and its name."""
    if group != "corner":
        return cases.lake(n, seed, holes), f"{n}x{n} seed {seed} holes {holes:.2f}"
    from deepqsq.models import prism

    path = folder / f"corner{n}_{seed.replace('/', '_')}.prism"
    path.write_text(cases.corner_lake_prism(n, n, seed))
    return prism.load(path), f"corner {n}x{n} p1={seed}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="all", choices=["test", "generated", "random", "recurrence", "corner", "all"])
    ap.add_argument("--max-seconds", type=float, default=120.0, help="pmax's time allowance per case")
    ap.add_argument("--json", type=Path, help="also write one JSON object per case to this file")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="deepqsq-certified-"))
    rows = []
    print("set | lake | formula | product states | Pmax | precision | method | pmax s | policy s")
    for group, n, seed, holes, formula in selected(args.set):
        model, name = load(group, n, seed, holes, folder)
        t0 = time.perf_counter()
        product = build_product(model, Task(formula))
        res = pmax(model, formula, product=product, max_seconds=args.max_seconds, warn=False)
        t1 = time.perf_counter()
        own = policy_satisfaction(product, res.policy, warn=False)
        t2 = time.perf_counter()
        row = {
            "set": group,
            "lake": name,
            "formula": "TRAP_TASK" if formula == TRAP_TASK else formula,
            "product_states": product.n_states,
            "pmax": res.pmax,
            "precision": res.precision,
            "method": res.method,
            "seconds": t1 - t0,
            "policy_precision": own.precision,
            "policy_seconds": t2 - t1,
        }
        rows.append(row)
        print(
            f"{group} | {row['lake']} | {row['formula']} | {product.n_states:,} | {res.pmax:.12f} | "
            f"{res.precision:.1e} | {res.method} | {row['seconds']:.2f} | {row['policy_seconds']:.2f}",
            flush=True,
        )
    met = sum(r["precision"] <= 1e-9 and r["seconds"] <= 60 for r in rows)
    worst = max(rows, key=lambda r: r["precision"])
    slowest = max(rows, key=lambda r: r["seconds"])
    print(
        f"\n{met} of {len(rows)} cases at precision <= 1e-9 within 60 s; widest {worst['precision']:.1e} "
        f"({worst['lake']}), slowest {slowest['seconds']:.1f} s ({slowest['lake']})"
    )
    if args.json:
        args.json.write_text("".join(json.dumps(r) + "\n" for r in rows))


if __name__ == "__main__":
    main()
