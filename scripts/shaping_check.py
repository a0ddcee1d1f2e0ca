"""Does shaping change what the optimal policy satisfies? Exact answers on the paper's
grids and on random models (docs/product.md, "Shaping").

Run: python scripts/shaping_check.py [--random 200] [--seed 0]

For each model and task the optimal policy of the discounted return (Eq. 11-12) is
computed exactly without shaping, with the paper's shaping (Eq. 13-15, on the product
augmented with its frontier T_Φ) and with a Markov potential shaping, and its exact
satisfaction probability compared (deepqsq.exact.shaping.shaping_check). Example 2 has
Pmax 0, so expected rounds and safety within 4,000 steps are compared there too.
"""

from __future__ import annotations

import argparse

import numpy as np

from deepqsq.envspec import exact_model, make_env
from deepqsq.exact.shaping import shaping_check
from deepqsq.models.random import random_mdp
from deepqsq.product.task import Task

PAPER = [
    ("Example 1, deterministic", "deepqsq/SafeAbsorbingGrid-v0", {}, "(FG a | FG b) & G !c", None),
    ("Example 1, stochastic", "deepqsq/SafeAbsorbingGrid-v0", {"stochastic": True}, "(FG a | FG b) & G !c", None),
    ("Example 2", "deepqsq/SlipperyGrid-v0", {"p": 0.15}, "GF(goal1 & F goal2) & G !unsafe", 4000),
]
FORMULAS = ("GF a & GF b & G !c", "GF(a & F b) & G !c", "(FG a | FG b) & G !c", "GF a & F b")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=200, help="random models per formula")
    ap.add_argument("--states", type=int, default=12, help="states per random model")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print("| model | Pmax | unshaped | paper's shaping | potential shaping |")
    print("|---|---|---|---|---|")
    for name, env_id, kwargs, formula, horizon in PAPER:
        c = shaping_check(exact_model(make_env(env_id, kwargs)), Task(formula), horizon=horizon)
        cells = [f"{c.satisfaction[v]:.6f}" for v in ("unshaped", "paper", "potential")]
        if horizon:
            cells = [f"{s} (E[rounds] {c.rounds[v]:.3f})" for s, v in zip(cells, ("unshaped", "paper", "potential"))]
        print(f"| {name} | {c.pmax:.6f} | " + " | ".join(cells) + " |")
    rng = np.random.default_rng(args.seed)
    print()
    print("| formula | models | unshaped below Pmax | paper shaping lowers it | raises it | potential moves it |")
    print("|---|---|---|---|---|---|")
    for formula in FORMULAS:
        task = Task(formula)
        below = lower = higher = moved = 0
        for _ in range(args.random):
            c = shaping_check(random_mdp(rng, args.states, ("a", "b", "c"), n_actions=3, label_p=0.25), task)
            sat = c.satisfaction
            below += sat["unshaped"] < c.pmax - 1e-8
            lower += sat["paper"] < sat["unshaped"] - 1e-8
            higher += sat["paper"] > sat["unshaped"] + 1e-8
            moved += abs(sat["potential"] - sat["unshaped"]) > 1e-8
        print(f"| `{formula}` | {args.random} | {below} | {lower} | {higher} | {moved} |")


if __name__ == "__main__":
    main()
