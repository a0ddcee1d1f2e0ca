"""PRISM models through stormpy (the ``prism`` extra: ``pip install 'deepqsq[prism]'``).

A PRISM MDP (or DTMC, read as an MDP with one action) is built with Storm's sparse
engine and turned into an :class:`~deepqsq.models.mdp.ExplicitMDP`:

* states are Storm's state indices; the initial distribution is uniform over Storm's
  initial states;
* propositions are the PRISM labels (``label "goal" = ...;``), except Storm's
  built-in ``init`` and ``deadlock``;
* actions are the command labels (``[left] ...``); an unlabelled choice is named
  ``#k`` after its position among the state's choices, and a label that names two
  choices of one state is disambiguated as ``label#k``.

:func:`to_prism` writes any explicit model as PRISM text, so that Storm can check it
independently.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from deepqsq.errors import ModelError
from deepqsq.models.mdp import ExplicitMDP

_BUILTIN_LABELS = {"init", "deadlock"}


def _stormpy():
    try:
        import stormpy
    except ImportError:  # pragma: no cover - depends on the install
        raise ModelError("PRISM models need stormpy: pip install 'deepqsq[prism]'") from None
    return stormpy


def load(path: str | os.PathLike, constants: str = "") -> ExplicitMDP:
    """Build a PRISM MDP or DTMC file into an explicit model.

    Args:
        path: The ``.prism`` / ``.nm`` file.
        constants: Undefined constants, Storm style: ``"N=3,p=0.5"``.

    Raises:
        ModelError: If stormpy is missing, the file does not parse, or the model is
            not an MDP or DTMC.

    """
    stormpy = _stormpy()
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such file")
    try:
        program = stormpy.parse_prism_program(str(p))
        if constants:
            program = _define_constants(stormpy, program, constants, p)
        missing = sorted(c.name for c in program.get_undefined_constants())
        if missing:
            raise ModelError(f"{p}: undefined constants {', '.join(missing)}: give them as constants='name=value,...'")
        options = stormpy.BuilderOptions()
        options.set_build_all_labels()
        options.set_build_choice_labels(True)
        options.set_build_state_valuations(True)
        model = stormpy.build_model(program, options=options)
    except ModelError:
        raise
    except Exception as exc:  # stormpy raises RuntimeError subclasses with long texts
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
        raise ModelError(f"{p}: {first}") from None
    return from_storm(model, str(p))


def _define_constants(stormpy, program, text: str, path: Path):
    """Give values to undefined constants: ``"N=3,p=0.5,flag=true"``."""
    undefined = {c.name: c for c in program.get_undefined_constants()}
    em = program.expression_manager
    defs = {}
    for item in text.split(","):
        name, sep, value = (x.strip() for x in item.partition("="))
        if not sep or not name:
            raise ModelError(f"{path}: constants: {item!r} must look like name=value")
        const = undefined.get(name)
        if const is None:
            raise ModelError(f"{path}: constants: {name!r} is not an undefined constant of the model")
        kind = const.type
        try:
            if kind.is_boolean:
                if value not in ("true", "false"):
                    raise ValueError
                expr = em.boolean(value == "true")
            elif kind.is_integer:
                expr = em.integer(int(value))
            else:
                expr = em.rational(stormpy.Rational(value))
        except (ValueError, RuntimeError, TypeError):
            raise ModelError(f"{path}: constants: {name}={value!r} is not a valid value") from None
        defs[const.expression_variable] = expr
    return program.define_undefined_constants(defs)


def from_storm(model, source: str = "PRISM model") -> ExplicitMDP:
    """Convert a built stormpy sparse MDP or DTMC."""
    if model.model_type.name not in ("MDP", "DTMC"):
        raise ModelError(f"{source}: model type {model.model_type} is not an MDP or DTMC")
    choice_labels = model.choice_labeling if model.has_choice_labeling() else None
    action_index: dict[str, int] = {}
    rows: list[tuple[int, int, int, float]] = []
    for state in model.states:
        seen: dict[str, int] = {}
        for k, action in enumerate(state.actions):
            choice = model.transition_matrix.get_row_group_start(state.id) + k
            labels = sorted(choice_labels.get_labels_of_choice(choice)) if choice_labels else []
            name = "+".join(labels) if labels else f"#{k}"
            if name in seen:
                name = f"{name}#{k}"
            seen[name] = k
            a = action_index.setdefault(name, len(action_index))
            for tr in action.transitions:
                rows.append((state.id, a, int(tr.column), float(tr.value)))
    labels = [sorted(set(model.labeling.get_labels_of_state(s)) - _BUILTIN_LABELS) for s in range(model.nr_states)]
    initial = np.zeros(model.nr_states)
    initial[list(model.initial_states)] = 1.0 / len(model.initial_states)
    names = None
    if model.has_state_valuations():
        names = [model.state_valuations.to_string(s) for s in range(model.nr_states)]
    actions = sorted(action_index, key=action_index.get)
    try:
        return ExplicitMDP.from_transitions(actions, rows, labels, initial, n_states=model.nr_states, state_names=names)
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None


def _quote(name: str) -> str:
    return '"' + name.replace('"', "") + '"'


def to_prism(model: ExplicitMDP, propositions: Iterable[str] = ()) -> str:
    """PRISM text of an explicit model (one module, one variable ``s``).

    Action labels are dropped (PRISM does not need them for model checking); every
    ``(state, action)`` pair becomes one command. Proposition names must be valid
    PRISM identifiers.

    Args:
        model: The model.
        propositions: Extra labels to declare (as ``false`` where no state has them),
            so that formulas over them can be checked.

    """
    n = model.n_states
    starts = model.start_states
    if len(starts) != 1:
        raise ModelError("to_prism needs a model with one initial state")
    lines = ["mdp", "", "module m", f"  s : [0..{n - 1}] init {int(starts[0])};"]
    sa = model.src * model.n_actions + model.act
    bounds = np.flatnonzero(np.diff(np.concatenate([[-1], sa]))) if len(sa) else []
    ends = list(bounds[1:]) + [len(sa)]
    for b, e in zip(bounds, ends, strict=True):
        s = int(model.src[b])
        parts = [f"{float(p)!r}:(s'={int(d)})" for d, p in zip(model.dst[b:e], model.prob[b:e], strict=True)]
        lines.append(f"  [] s={s} -> " + " + ".join(parts) + ";")
    lines.append("endmodule")
    lines.append("")
    for prop in sorted(model.propositions | set(propositions)):
        states = [s for s in range(n) if prop in model.labels[s]]
        expr = " | ".join(f"s={s}" for s in states) if states else "false"
        lines.append(f"label {_quote(prop)} = {expr};")
    return "\n".join(lines) + "\n"


def storm_formula(formula) -> str:
    """An LTL formula in Storm's syntax, fully parenthesised.

    Storm lets ``F``, ``G``, ``X`` reach as far right as they can and binds ``U``
    looser than ``&`` (NOTES section 4), so every operand is parenthesised;
    ``W``, ``M``, ``R``, ``->``, ``<->`` and ``xor`` are rewritten with Spot first.
    """
    import spot

    from deepqsq.automata.spot_adapter import parse_formula

    f = spot.unabbreviate(parse_formula(formula), "eiMRW^")

    def text(g) -> str:
        k = g.kind()
        if k == spot.op_tt:
            return "true"
        if k == spot.op_ff:
            return "false"
        if k == spot.op_ap:
            return f'"{g.ap_name()}"'
        parts = [text(c) for c in g]
        if k == spot.op_Not:
            return f"!({parts[0]})"
        if k in (spot.op_And, spot.op_Or):
            sep = " & " if k == spot.op_And else " | "
            return "(" + sep.join(f"({c})" for c in parts) + ")"
        if k in (spot.op_X, spot.op_F, spot.op_G):
            return f"{'XFG'[[spot.op_X, spot.op_F, spot.op_G].index(k)]} ({parts[0]})"
        if k == spot.op_U:
            return f"(({parts[0]}) U ({parts[1]}))"
        raise ValueError(f"cannot write {g} for Storm")

    return text(f)
