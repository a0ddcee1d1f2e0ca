"""The ``deepqsq`` command line.

Every subcommand lives in its own module and registers itself with :func:`main`'s
parser. Bad input of any kind (arguments, formulas, model files, layouts, configs)
ends with one line on stderr, ``deepqsq: error: ...``, and exit status 2; warnings
are printed as ``deepqsq: warning: ...`` lines.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from deepqsq.errors import DeepqsqError, UsageError, one_line

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors raised as :class:`UsageError`."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.partition(" ")[2]
        raise UsageError(f"{command}: {message}" if command else message)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"deepqsq: warning: {one_line(message)}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every subcommand."""
    from deepqsq import __version__
    from deepqsq.cli import automaton, compare, pmax, quantum, tasks, train

    parser = _Parser(prog="deepqsq", description="Safe RL under LTL tasks (E-LDGBA products, exact evaluation).")
    parser.add_argument("--version", action="version", version=f"deepqsq {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in (train, compare, pmax, automaton, quantum, tasks):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    warnings.showwarning = _show_warning
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        return int(args.run(args) or 0)
    except DeepqsqError as exc:
        print(f"deepqsq: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("deepqsq: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
