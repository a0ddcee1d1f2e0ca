"""Benchmark: sound exact evaluation of large PRISM models (load, product, solve).

Run: python scripts/bench/exact.py [--sizes 50 100] [--counters 80] [--keep DIR]

Models (written as PRISM files, then loaded as a user would with ``prism:PATH``):

* ``corner lake N``: the N x N multi-goal frozen lake of ``envs.grid.lake.corner_lake``
  with sideways slips 7/8, task ``TRAP_TASK`` (three goals, two kinds of trap);
* ``corner lake N, p=1/3``: the same with every direction 1/3;
* ``counters K``: three counters 0..K-1 that each step up with probability 0.9
  (K = 80: 512,000 states, 1.5 million choices), task ``F stop`` (all at K-1).

Prints per model: Storm's own parse + build time, deepqsq's load time (which includes
Storm's build and the import self-check), the self-check alone (``prism.self_check``
on a model Storm builds again), the load's ratio to Storm's build, the product build,
the solve (``pmax`` with its guaranteed precision), the method used, and the
satisfaction of the returned policy evaluated on its own. ``--sizes`` without values
skips the lakes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from deepqsq.exact import build_product, pmax, policy_satisfaction
from deepqsq.models import prism
from deepqsq.product import Task
from envs.grid.lake import TRAP_TASK, corner_lake
from envs.grid.prism import layout_to_prism


def counters_prism(k: int) -> str:
    """Three independent counters; ``stop`` once all reach ``k - 1``."""
    lines = ["mdp", f"const int N = {k - 1};"]
    for name, var in (("a", "x"), ("b", "y"), ("c", "z")):
        lines += [
            f"module {name}",
            f"  {var} : [0..N] init 0;",
            f"  [{var}up] {var}<N -> 0.9:({var}'={var}+1) + 0.1:true;",
        ]
        if name == "c":
            lines.append("  [done] x=N & y=N & z=N -> true;")
        lines.append("endmodule")
    lines.append('label "stop" = x=N & y=N & z=N;')
    return "\n".join(lines) + "\n"


def storm_build(path: Path):
    """Storm's own parse + build (as ``prism.load`` asks for it): ``(seconds, model)``."""
    import stormpy

    t0 = time.perf_counter()
    program = stormpy.parse_prism_program(str(path))
    options = stormpy.BuilderOptions()
    options.set_build_all_labels()
    options.set_build_choice_labels(True)
    options.set_build_state_valuations(True)
    built = stormpy.build_model(program, options=options)
    return time.perf_counter() - t0, built


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[50, 100], help="lake sizes (none: no lakes)")
    ap.add_argument("--counters", type=int, default=80, help="counter range K (K^3 states)")
    ap.add_argument("--keep", type=Path, help="write the PRISM files here (default: a temporary folder)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    folder = args.keep or Path(tempfile.mkdtemp(prefix="deepqsq-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    models = []
    for n in args.sizes:
        for p, tag in ((7 / 8, ""), (1 / 3, ", p=1/3")):
            path = folder / f"lake{n}{'u' if tag else ''}.prism"
            path.write_text(layout_to_prism(corner_lake(n, n), "sideways", p))
            models.append((f"corner lake {n}{tag}", path, TRAP_TASK))
    path = folder / f"counters{args.counters}.prism"
    path.write_text(counters_prism(args.counters))
    models.append((f"counters {args.counters}", path, "F stop"))
    header = ("model", "states", "product", "Storm build s", "load s", "self-check s", "load/Storm", "product s")
    header += ("solve s",)
    print(" | ".join(header) + " | Pmax | precision | method | policy's satisfaction")
    for name, path, formula in models:
        storm, built = storm_build(path)
        t0 = time.perf_counter()
        model = prism.load(path)
        t1 = time.perf_counter()
        load = t1 - t0
        prism.self_check(built, model)
        check = time.perf_counter() - t1
        del built
        t1 = time.perf_counter()
        task = Task(formula)
        product = build_product(model, task)
        t2 = time.perf_counter()
        res = pmax(model, task, product=product, warn=False)
        t3 = time.perf_counter()
        own = policy_satisfaction(product, res.policy, warn=False)
        print(
            f"{name} | {model.n_states:,} | {product.n_states:,} | {storm:.2f} | {load:.2f} | {check:.2f} | "
            f"{load / storm:.2f} | {t2 - t1:.2f} | {t3 - t2:.2f} | {res.pmax:.10f} | {res.precision:.1e} | "
            f"{res.method} | {own.probability:.10f} ± {own.precision:.1e}",
            flush=True,
        )
    print(f"\nPRISM files in {folder}")


if __name__ == "__main__":
    main()
