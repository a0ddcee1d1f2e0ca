"""``deepqsq automaton``: translate a formula and show or export the LDGBA."""

from __future__ import annotations

import argparse
import json


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "automaton",
        help="translate an LTL formula into an LDGBA and show it",
        description="Translate an LTL formula into a limit-deterministic generalized Büchi automaton (Spot).",
    )
    p.add_argument("formula", help="LTL formula in Spot syntax, e.g. '(FG a | FG b) & G !c'")
    p.add_argument("--hoa", metavar="PATH", help="write HOA (ε-moves folded into the next letter); - for stdout")
    p.add_argument("--dot", metavar="PATH", help="write Graphviz dot; - for stdout")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from deepqsq.automata import ELDGBA, translate
    from deepqsq.automata.export import to_dot, to_hoa
    from deepqsq.cli.common import write_output

    ldgba = translate(args.formula)
    summary = ldgba.summary()
    summary["eldgba_states"] = ELDGBA.from_ldgba(ldgba).n_states
    hoa = to_hoa(ldgba) if args.hoa else None
    dot = to_dot(ldgba) if args.dot else None
    if hoa is not None:
        write_output(args.hoa, hoa)
    if dot is not None:
        write_output(args.dot, dot)
    if "-" in (args.hoa, args.dot):
        return 0
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"formula        {summary['formula']}")
    print(f"propositions   {', '.join(summary['aps']) or '(none)'}")
    print(f"states         {summary['states']} (initial {summary['initial']})")
    print(f"Q_N            {len(summary['Q_N'])}: {' '.join(summary['Q_N']) or '-'}")
    print(f"Q_D            {len(summary['Q_D'])}: {' '.join(summary['Q_D'])}")
    for j, members in enumerate(summary["accepting_sets"]):
        print(f"F{j + 1:<13} {' '.join(members) or '(empty)'}")
    print(f"ε-actions      {summary['eps_actions']} ({summary['eps_moves']} ε-moves)")
    print(f"sinks          {' '.join(summary['sinks']) or '-'}")
    if summary["safety_formula"]:
        unsafe = ", ".join(summary["unsafe_aps"]) or "-"
        print(f"safety part    {summary['safety_formula']} (violation sink; unsafe labels: {unsafe})")
    print(f"E-LDGBA        {summary['eldgba_states']} states (q, T)")
    return 0
