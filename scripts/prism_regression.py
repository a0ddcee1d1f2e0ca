"""The PRISM regression suite: small models under tests/data/prism/ and their answers.

Run: python scripts/prism_regression.py [--write]

For every model and formula listed in :data:`SUITE`, computes

* ``storm``: Storm's value (stormpy, sparse engine, default settings: ``Pmax=?`` for an
  MDP, ``P=?`` for a DTMC, the LTL formula written by ``storm_formula``), from the
  initial state; for several initial states their mean, which is Pmax from the uniform
  initial distribution that deepqsq gives such a model;
* ``storm_exact``: the same in Storm's exact arithmetic (rational numbers), as a fraction;
* ``ours``: ``deepqsq.exact.pmax`` on the model as ``deepqsq.models.prism.load`` reads it.

Without ``--write`` it prints the table and exits with status 1 if any two of the three
disagree (beyond 1e-6 relative for Storm's floating-point value, Storm's default
precision, and 2e-9 absolute between ours and the exact value). ``--write`` stores the
values in tests/data/prism/regression.json (refusing while they disagree), which
tests/test_prism_regression.py checks on every run.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "prism"
MANIFEST = DATA / "regression.json"

SUITE: list[tuple[str, str, list[str]]] = [
    # (model file, undefined constants, formulas in Spot syntax)
    (
        "qubit.prism",
        "",
        ["(G F Rzero) & (G F Rone)", "F Rzero", "F G Rone", "X X Rone", "Rzero U (Rone & X Rzero)"],
    ),
    (
        "die_by_coins.prism",
        "",
        [
            "F Six",
            "F (Thrown & even_2)",
            "!Retry_1 U d1",
            "G !Six",
            "F d1 | F Six",
            "F (Retry_1 & F Six)",
            "(F Six) <-> (F even_2)",
        ],
    ),
    (
        "gambler.prism",
        "N=7",
        [
            "F rich",
            "!Broke U rich",
            "F (_half & X Broke)",
            "G !Broke",
            "F _half & F Broke",
            "(F rich) xor (F Broke)",
            "_half M !Broke",
        ],
    ),
    (
        "peterson.prism",
        "",
        [
            "G !BOTH",
            "F BOTH",
            "G F crit1 & G F Crit_2",
            "X X X crit1",
            "!crit1 U (Crit_2 & X Crit_2)",
            "G (wait_1 -> F crit1)",
            "!BOTH W crit1",
        ],
    ),
    (
        "lossy_channel.prism",
        "LOSS=0.2",
        ["F ACKED", "!gave_up U Delivered", "F (Delivered & F gave_up)", "F try2", "G !gave_up", "F (try2 & X ACKED)"],
    ),
    (
        "robot_grid.prism",
        "",
        [
            "G !Hazard & F T1 & F T2",
            "!Hazard U T1",
            "G !Hazard & G F T1 & G F home",
            "F (T1 & X X home)",
            "F T2",
            "G !Unreach_9",
            "F Unreach_9",
        ],
    ),
    (
        "fork_duplicates.prism",
        "",
        [
            "X Left_1",
            "X (Left_1 | right2)",
            "X END",
            '"Fork" U END',
            "X p0x41",
            "F _ & G !right2",
            'G ("Fork" | Left_1 | right2)',
        ],
    ),
    (
        "token_ring.prism",
        "",
        [
            "G F Tok0 & G F tok_1 & G F TOK2",
            "X X TOK2",
            "!TOK2 U (tok_1 & X tok_1)",
            "F Busy__0",
            "X X X Busy__0",
            "tok_1 R !TOK2",
            "G (TOK2 -> X (TOK2 | Tok0))",
        ],
    ),
    (
        "coins.prism",
        "pB=0.55",
        ["G F Streak2", "F G Heads", "X (Heads & X Heads)", "G F Heads & G F tails_", "(X Heads) -> (X X Streak2)"],
    ),
    ("walk_init.prism", "", ["F edge_r", "!Edge_L U edge_r", "G !mid_2", "F (mid_2 & X X edge_r)"]),
    (
        "lift.prism",
        "EXPRESS=false",
        [
            "G F Served",
            "X X Served",
            "X X X Served",
            "X X X X X Served",
            "G (Served -> X !Served)",
            'G F Served & G F "Ground0"',
        ],
    ),
    # Spot reads a bare Full as F(ull): labels starting with F, G or X are quoted.
    ("queue.prism", "K=4", ['F "Full"', "G F empty_", '!"Full" U (Q2 & X Q2)', 'X (!empty_ U "Full")', 'G !"Full"']),
]

STORM_REL = 1e-6
"""Storm's floating-point answers are compared within this relative error (its default precision)."""
OURS_ABS = 2e-9
"""deepqsq's answers are guaranteed within 1e-9 each; two of them within this."""


def storm_values(path: Path, constants: str, formula: str) -> tuple[float, Fraction]:
    """Storm's value in floating point and in exact arithmetic (the mean over initial states)."""
    import stormpy

    from deepqsq.models.prism import storm_formula

    program = stormpy.parse_prism_program(str(path))
    kind = "Pmax=?" if program.model_type.name == "MDP" else "P=?"
    props = stormpy.parse_properties(f"{kind} [ {storm_formula(formula)} ]", program)
    if constants:
        program, props = stormpy.instantiate_constants(program, constants, props)
    out = []
    for value_type in (float, stormpy.Rational):
        model = stormpy.build_model[value_type](program, props)
        result = stormpy.model_checking(model, props[0])
        values = [result.get_value(s) for s in model.initial_states]
        if value_type is float:
            out.append(sum(values) / len(values))
        else:
            out.append(sum((Fraction(str(v)) for v in values), Fraction(0)) / len(values))
    return out[0], out[1]


def our_value(path: Path, constants: str, formula: str) -> float:
    """deepqsq's Pmax on the model as ``prism.load`` reads it."""
    from deepqsq.exact import pmax
    from deepqsq.models import prism

    return float(pmax(prism.load(path, constants=constants), formula, warn=False).pmax)


def compute() -> list[dict]:
    """Every model's values, and whether the three answers agree."""
    rows = []
    for name, constants, formulas in SUITE:
        entry = {"model": name, "constants": constants, "formulas": []}
        for formula in formulas:
            storm, exact = storm_values(DATA / name, constants, formula)
            ours = our_value(DATA / name, constants, formula)
            agree = (
                abs(storm - float(exact)) <= STORM_REL * abs(float(exact)) + 1e-12
                and abs(ours - float(exact)) <= OURS_ABS
            )
            entry["formulas"].append(
                {
                    "formula": formula,
                    "storm": storm,
                    "storm_exact": f"{exact.numerator}/{exact.denominator}",
                    "ours": ours,
                    "agree": agree,
                }
            )
        rows.append(entry)
    return rows


def main() -> int:
    """Print the table; with ``--write``, store it (only when everything agrees)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"store the values in {MANIFEST.relative_to(ROOT)}")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rows = compute()
    bad = 0
    print("model | constants | formula | Storm | Storm exact | ours | agree")
    for entry in rows:
        for f in entry["formulas"]:
            exact = Fraction(f["storm_exact"])
            print(
                f"{entry['model']} | {entry['constants'] or '-'} | {f['formula']} | {f['storm']:.10g} | "
                f"{f['storm_exact']} = {float(exact):.10g} | {f['ours']:.10g} | {'yes' if f['agree'] else 'NO'}"
            )
            bad += not f["agree"]
    n = sum(len(e["formulas"]) for e in rows)
    print(f"\n{len(rows)} models, {n} formulas, {bad} disagreement(s)")
    if bad:
        return 1
    if args.write:
        for entry in rows:
            for f in entry["formulas"]:
                del f["agree"]
        MANIFEST.write_text(json.dumps({"models": rows}, indent=1) + "\n")
        print(f"wrote {MANIFEST.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
