"""``deepqsq train``: train a learner (Algorithm 1, DQN, PPO) from a config."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from deepqsq.cli.common import add_overrides_argument
from deepqsq.errors import UsageError


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "train",
        help="train a learner from a YAML config",
        description=(
            "Train from a YAML config (built-in defaults: the paper's Example 1 with safety values). "
            "Writes config.yaml, metrics.csv, summary.json, checkpoint.pkl and plots/ to the run directory."
        ),
    )
    p.add_argument("config", nargs="?", help="YAML config (default: built-in defaults)")
    p.add_argument("--out", help="run directory (default: runs/<config name>-<time>)")
    add_overrides_argument(p, "override a key, e.g. train.runs=3")
    p.add_argument("--resume", metavar="DIR", help="continue an interrupted run from its checkpoint")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--print-config", action="store_true", help="print the resolved config (with docs) and exit")
    p.add_argument(
        "--save-model",
        metavar="PATH",
        help="also save the trained learner as a model file (train.runs=1), loadable by deepqsq.QLearning/DQN/PPO.load",
    )
    p.set_defaults(run=run)


def _out_dir(args: argparse.Namespace) -> Path:
    if args.out:
        return Path(args.out)
    stem = Path(args.config).stem if args.config else "default"
    return Path("runs") / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from deepqsq.config import dump_yaml, load_config
    from deepqsq.training.run import config_from_checkpoint, dumps, format_summary, prepare, train
    from deepqsq.training.trainer import Interrupted, Trainer

    resume = None
    if args.resume:
        if args.config or args.overrides or args.out:
            raise UsageError("train: --resume DIR takes no CONFIG, --set or --out (the run keeps its own)")
        out = Path(args.resume)
        if not out.is_dir():
            raise UsageError(f"train: --resume {args.resume}: no such directory")
        resume = Trainer.read_checkpoint(out)
        config = config_from_checkpoint(resume)
    else:
        config = load_config(args.config, args.overrides)
        out = _out_dir(args)
        if args.print_config:
            sys.stdout.write(dump_yaml(config))
            return 0
        if (out / "checkpoint.pkl").exists():
            raise UsageError(f"train: {out} already holds a run; use --resume {out} or another --out")
    if args.save_model and config.train.runs != 1:
        raise UsageError(f"train: --save-model saves one run; this config has train.runs={config.train.runs}")
    prep = prepare(config)  # every input problem is reported before anything is written
    try:
        summary = train(prep, out, progress=not args.quiet and sys.stderr.isatty(), resume=resume)
    except Interrupted:
        print(f"deepqsq: interrupted; checkpoint written, continue with: deepqsq train --resume {out}", file=sys.stderr)
        return 130
    if args.save_model:
        from deepqsq.agents import model_class

        model_class(config.agent.kind).from_prepared(prep, out).save(args.save_model)
    if args.json:
        print(dumps(summary))
    else:
        print(format_summary(summary))
        print(f"run directory: {out}")
    return 0
