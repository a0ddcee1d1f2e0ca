"""Argument helpers shared by subcommands."""

from __future__ import annotations

import json
import sys
from typing import Any

from deepqsq.errors import UsageError
from deepqsq.io import write_text_atomic

DEFAULT_ENV = "deepqsq/SafeAbsorbingGrid-v0"


def json_object(text: str, what: str) -> dict[str, Any]:
    """Parse a JSON object given on the command line."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{what} is not valid JSON: {exc.msg} at column {exc.colno}") from None
    if not isinstance(value, dict):
        raise UsageError(f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def formula_for(env_id: str, env, formula: str | None) -> str:
    """The formula given, or the environment's default (the paper's for its grids)."""
    if formula is not None:
        return formula
    from deepqsq.contract import describe

    default = describe(env).default_formula
    if default is None:
        raise UsageError(f"--formula is required for environment {env_id!r}")
    return default


def write_output(path: str, text: str) -> None:
    """Write to a file atomically, or to stdout for ``-``."""
    if path == "-":
        sys.stdout.write(text)
    else:
        write_text_atomic(path, text)


def add_overrides_argument(parser, help_text: str) -> None:
    """The repeatable ``--set KEY=VALUE`` option (into ``args.overrides``)."""
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help_text)
