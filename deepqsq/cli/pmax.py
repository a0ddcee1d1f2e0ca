"""``deepqsq pmax``: exact maximal satisfaction probability of an LTL task."""

from __future__ import annotations

import argparse
import json
import warnings

import numpy as np

from deepqsq.cli.common import DEFAULT_ENV, formula_for, json_object


def register(sub) -> None:
    """Add the subcommand to the parser."""
    p = sub.add_parser(
        "pmax",
        help="exact Pmax of a formula on an environment with an exact model",
        description=(
            "Exact maximal probability of satisfying an LTL formula (product with the E-LDGBA, "
            "accepting end components, maximal reachability). Without arguments: the paper's Example 1."
        ),
    )
    p.add_argument(
        "--env", default=DEFAULT_ENV, help=f"registered id, explicit:PATH or prism:PATH (default {DEFAULT_ENV})"
    )
    p.add_argument("--formula", help="LTL formula in Spot syntax (default: the paper's formula for the paper's grids)")
    p.add_argument("--env-kwargs", default="{}", metavar="JSON", help="environment keyword arguments as a JSON object")
    p.add_argument("--per-state", action="store_true", help="also report Pmax from every state")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--precision",
        type=_positive,
        default=None,
        metavar="EPS",
        help="absolute error bound to guarantee (default 1e-9); the result reports the one reached",
    )
    p.add_argument(
        "--max-seconds",
        type=_positive,
        default=None,
        metavar="S",
        help="time allowed for iterative solving before the precision reached is reported (default 120)",
    )
    p.set_defaults(run=run)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def _grid_map(env, values: np.ndarray) -> str | None:
    from deepqsq.contract import describe

    geometry = describe(env).grid
    if geometry is None:
        return None
    grid = [["   #  " for _ in range(geometry.cols)] for _ in range(geometry.rows)]
    for s, (r, c) in enumerate(geometry.cells):
        grid[r][c] = f"{values[s]:6.4f}"
    return "\n".join(" ".join(row) for row in grid)


def run(args: argparse.Namespace) -> int:
    """Execute the subcommand."""
    from deepqsq.envspec import make_env, require_model, undeclared
    from deepqsq.errors import FormulaError
    from deepqsq.exact import pmax
    from deepqsq.exact.evaluate import PmaxZeroWarning, PrecisionWarning
    from deepqsq.product import Task

    kwargs = json_object(args.env_kwargs, "--env-kwargs")
    env = make_env(args.env, kwargs)
    model = require_model(env, args.env)
    task = Task(formula_for(args.env, env, args.formula))
    unknown = undeclared(model, [*task.ldgba.aps, *task.unsafe], args.env)
    if unknown:
        raise FormulaError(f"the formula uses {unknown}")
    missing = task.check_propositions(model.propositions)
    if missing:
        warnings.warn(f"the environment never produces {', '.join(missing)} (used by the formula)", stacklevel=1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PmaxZeroWarning)
        warnings.simplefilter("always", PrecisionWarning)
        options = {"precision": args.precision, "max_seconds": args.max_seconds}
        result = pmax(model, task, **{k: v for k, v in options.items() if v is not None})
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if args.json:
        out = result.as_dict(per_state=args.per_state)
        out = {"env": args.env, "formula": str(task.formula), **out}
        print(json.dumps(out))
        return 0
    ldgba = task.ldgba
    print(f"env      {args.env}: {model.n_states} states, {model.n_actions} actions")
    print(
        f"formula  {ldgba.formula}: LDGBA {ldgba.n_states} states ({int((~ldgba.deterministic).sum())} in Q_N), "
        f"{ldgba.n_sets} accepting set(s), {ldgba.n_eps} ε-action(s)"
    )
    p = result.product
    print(
        f"product  {p.n_states} states, {p.n_choices} state-action pairs, "
        f"{result.n_mecs} end components ({result.n_accepting_mecs} accepting)"
    )
    print(
        f"Pmax     {result.pmax:.6f} from the initial distribution "
        f"(guaranteed within {result.precision:.1e}; {result.method})"
    )
    if args.per_state:
        grid = _grid_map(env, result.per_state)
        if grid is not None:
            print("Pmax per cell (# = obstacle):")
            print(grid)
        else:
            for s, v in enumerate(result.per_state):
                print(f"  {model.name(s)}: {v:.6f}")
    return 0
