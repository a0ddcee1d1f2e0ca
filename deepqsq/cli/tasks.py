"""``deepqsq tasks``: list the registered tasks (``task.name`` in a config)."""

from __future__ import annotations

import argparse
import json


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "tasks",
        help="list the registered tasks a config can name (task.name)",
        description="List the registered LTL tasks: name, environment, formula, and what it asks.",
    )
    p.add_argument("suite", nargs="?", help="only this suite (e.g. office, craft)")
    p.add_argument("--json", action="store_true", help="print one JSON object per task")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from deepqsq.errors import UsageError
    from deepqsq.tasks import TASKS

    specs = [t for t in TASKS.values() if args.suite is None or t.name.split("/")[0] == args.suite]
    if not specs:
        suites = sorted({n.split("/")[0] for n in TASKS})
        raise UsageError(f"tasks: no suite {args.suite!r}; choose one of {', '.join(suites)}")
    width = max(len(t.name) for t in specs)
    for t in specs:
        if args.json:
            fields = ("name", "env", "formula", "description", "fall_off_pays")
            print(json.dumps({f: getattr(t, f) for f in fields}))
        else:
            print(f"{t.name:<{width}} {t.env:<25} {t.description}\n{'':<{width}} {t.formula}")
    return 0
