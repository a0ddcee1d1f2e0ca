"""``deepqsq compare``: variants x runs of a config, aggregated into tables and plots."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from deepqsq.cli.common import add_overrides_argument
from deepqsq.errors import UsageError


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "compare",
        help="run variants x runs of a config and aggregate them",
        description=(
            "Run every variant x run of a comparison spec (a base config, variants with --set-style overrides, "
            "runs per variant), then write comparison.csv, comparison.md and plots/. Running it again on the "
            "same directory executes only the runs that are missing."
        ),
    )
    p.add_argument("spec", help="comparison spec (YAML), e.g. configs/compare/table1.yaml")
    p.add_argument("--out", help="comparison directory (default: runs/compare-<spec name>)")
    p.add_argument("--backend", default="local", help="local (a process pool, the default) or ray")
    p.add_argument("--address", help="Ray cluster to join (--backend ray); default: start a local Ray")
    p.add_argument("--runs", type=int, help="runs per variant (overrides the spec)")
    add_overrides_argument(
        p, "override a config key in every variant (applied after the variants' own), e.g. train.episodes=10"
    )
    p.add_argument("--workers", type=int, help="runs at a time (default: the machine's cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _terminate(signum, frame) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from deepqsq.compare.backends import make_backend
    from deepqsq.compare.run import prepare_out, run_comparison
    from deepqsq.compare.spec import load_spec

    if args.backend not in ("local", "ray"):
        raise UsageError(f"compare: --backend must be local or ray, got {args.backend!r}")
    if args.runs is not None and args.runs < 1:
        raise UsageError(f"compare: --runs must be at least 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"compare: --workers must be at least 1, got {args.workers}")
    spec = load_spec(args.spec, runs=args.runs, overrides=tuple(args.overrides))
    backend = make_backend(args.backend, args.address, args.workers)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{Path(args.spec).stem}"
    prepare_out(out)
    tty = sys.stderr.isatty()
    previous = signal.signal(signal.SIGTERM, _terminate)  # SIGTERM cleans up like Ctrl-C
    t0 = time.perf_counter()
    try:
        backend.start()
        outcome = run_comparison(spec, out, backend, progress=not args.quiet and tty, log=not args.quiet and not tty)
    finally:
        backend.stop()
        signal.signal(signal.SIGTERM, previous)
    seconds = time.perf_counter() - t0
    print(
        f"{outcome.total} runs: {outcome.skipped} already done, {len(outcome.executed)} run now, "
        f"{len(outcome.failed)} failed ({seconds:.1f} s, backend {backend.name})"
    )
    for key, reason in outcome.failed.items():
        print(f"deepqsq: error: run {key} failed: {reason}", file=sys.stderr)
    print(f"results: {out / 'comparison.md'}")
    if outcome.failed:
        print(f"deepqsq: run the same command again to retry the {len(outcome.failed)} failed runs", file=sys.stderr)
        return 1
    return 0
