"""``deepqsq quantum``: the quantum selector's action distribution, and its figures."""

from __future__ import annotations

import argparse
import json

from deepqsq.errors import UsageError


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "quantum",
        help="action distribution of the noisy Grover selector (Algorithm 2)",
        description=(
            "Probability of each of M actions when MARKED is the best one, for the noisy Grover "
            "circuit of Algorithm 2 (exact tables, or seeded shots of the circuit)."
        ),
    )
    p.add_argument("--actions", type=int, default=4, metavar="M", help="number of available actions (default 4)")
    p.add_argument("--marked", type=int, default=0, help="the marked (best) action (default 0)")
    p.add_argument("--p-gate", type=float, default=0.1, help="depolarizing probability on h, x, cx (default 0.1)")
    p.add_argument("--p-meas", type=float, default=None, help="readout flip probability (default: --p-gate)")
    p.add_argument("--method", default="exact", help="exact or circuit (default exact)")
    p.add_argument("--shots", type=int, default=None, help="shots for --method circuit (default 8192)")
    p.add_argument("--backend", default=None, help="aer (default) or fake_belem, for --method circuit")
    p.add_argument("--seed", type=int, default=0, help="simulator seed for --method circuit")
    p.add_argument("--figures", metavar="DIR", help="write the Fig. 4 and Fig. 5 analogues to DIR and exit")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from pathlib import Path

    from deepqsq.quantum import action_distribution, grover_iterations, n_qubits

    if args.figures:
        from deepqsq.quantum.plots import backends, noise_levels

        out = Path(args.figures)
        noise_levels(out / "quantum_noise_levels.png")
        drawn = backends(out / "quantum_backends.png", seed=args.seed)
        print(f"wrote {out / 'quantum_noise_levels.png'} and {out / 'quantum_backends.png'} ({', '.join(drawn)})")
        return 0
    p_meas = args.p_gate if args.p_meas is None else args.p_meas
    try:
        dist = action_distribution(
            args.actions,
            args.marked,
            args.p_gate,
            p_meas,
            method=args.method,
            shots=args.shots,
            backend=args.backend,
            seed=args.seed,
        )
    except ValueError as exc:
        raise UsageError(f"quantum: {exc}") from None
    n = n_qubits(args.actions)
    if args.json:
        print(
            json.dumps(
                {
                    "actions": args.actions,
                    "marked": args.marked,
                    "p_gate": args.p_gate,
                    "p_meas": p_meas,
                    "method": args.method,
                    "qubits": n,
                    "iterations": grover_iterations(n),
                    "distribution": dist.tolist(),
                }
            )
        )
        return 0
    print(
        f"{args.actions} actions -> {n} qubits, {grover_iterations(n)} Grover iteration(s); marked {args.marked}; "
        f"p_gate {args.p_gate}, p_meas {p_meas}; method {args.method}"
    )
    for a, q in enumerate(dist):
        print(f"  action {a}{' (marked)' if a == args.marked else ''}: {q:.4f}")
    return 0
