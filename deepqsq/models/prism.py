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
import re
from collections.abc import Iterable, Sequence
from contextlib import contextmanager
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


_MODEL_TYPES = ("MDP", "DTMC")


def load(path: str | os.PathLike, constants: str = "") -> ExplicitMDP:
    """Build a PRISM MDP or DTMC file into an explicit model.

    The program's model type is checked before anything is built (a two-player game
    is refused at once, not after minutes of building). The built model reaches
    deepqsq as arrays (Storm's UMB export, read with numpy): no per-state Python
    loop, so a 500,000-state model loads in a few seconds.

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
    with _quiet_storm(), _storm_errors(p):
        try:
            program = stormpy.parse_prism_program(str(p))
        except Exception as exc:
            raise ModelError(_parse_message(p, exc)) from None
        kind = _model_type(program, p)
        if kind not in _MODEL_TYPES:
            raise ModelError(f"{p}: model type {kind} is not an MDP or DTMC")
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
    return from_storm(model, str(p))


@contextmanager
def _storm_errors(path: Path):
    """stormpy raises RuntimeError subclasses with long texts: one line, as a ModelError."""
    try:
        yield
    except ModelError:
        raise
    except Exception as exc:
        raise ModelError(f"{path}: {_first_line(exc)}") from None


@contextmanager
def _quiet_storm():
    """Storm logs its parse errors to stderr itself; the ModelError says it in one line."""
    from stormpy import developer

    level = developer.get_log_level()
    developer.set_log_level(developer.LogLevel.OFF)
    try:
        yield
    finally:
        developer.set_log_level(level)


_DECLARED = {
    "dtmc": "DTMC",
    "probabilistic": "DTMC",
    "mdp": "MDP",
    "nondeterministic": "MDP",
    "ctmc": "CTMC",
    "stochastic": "CTMC",
    "ma": "MA",
    "pomdp": "POMDP",
    "smg": "SMG",
    "pta": "PTA",
}


def _model_type(program, path: Path) -> str:
    """The program's model type, read before building (stormpy's enum lacks some types,
    e.g. SMG: then the keyword the file declares).
    """
    try:
        return program.model_type.name
    except (ValueError, TypeError, AttributeError):
        text = re.sub(r"//[^\n]*", " ", path.read_text(errors="replace"))
        words = re.findall(r"[A-Za-z_]+", text)
        return next((_DECLARED[w] for w in words if w in _DECLARED), "unknown")


def _first_line(exc: BaseException) -> str:
    return next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)


def _parse_message(path: Path, exc: BaseException) -> str:
    """Storm's parse error on one line; PRISM's ``<=>`` gets its own explanation."""
    text = _first_line(exc)
    try:
        source = path.read_text(errors="replace")
    except OSError:  # pragma: no cover - the file was readable a moment ago
        source = ""
    if "<=>" in source:
        line = next(k for k, ln in enumerate(source.splitlines(), 1) if "<=>" in ln)
        return (
            f"{path}: line {line}: Storm's PRISM parser (stormpy) does not accept '<=>'; "
            f"write 'a <=> b' as '(a) = (b)' (Storm's '=' on Booleans is 'if and only if') ({text})"
        )
    return f"{path}: {text}"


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


class ValuationNames(Sequence):
    """State names from Storm's state valuations (``[r=3 & c=4]``), made on access."""

    def __init__(self, variables: list[tuple[str, np.ndarray, bool]], n: int):
        self._variables = variables
        self._n = n

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, s):
        if isinstance(s, slice):
            return [self[k] for k in range(*s.indices(self._n))]
        if not -self._n <= s < self._n:
            raise IndexError(s)
        parts = []
        for name, values, boolean in self._variables:
            v = values[s]
            parts.append((name if v else f"!{name}") if boolean else f"{name}={int(v)}")
        return "[" + " & ".join(parts) + "]"


def _state_names(model, n: int) -> ValuationNames | None:
    if not model.has_state_valuations():
        return None
    val = model.state_valuations
    variables = []
    for var in sorted(val.get_all_variables(), key=lambda v: v.index):
        if var.has_boolean_type():
            values = np.zeros(n, dtype=bool)
            values[list(val.get_boolean_values(var))] = True
            variables.append((var.name, values, True))
        elif var.has_integer_type():
            variables.append((var.name, np.asarray(val.get_int64_values(var), dtype=np.int64), False))
    return ValuationNames(variables, n)


def _umb_arrays(model) -> dict:
    """The built model's arrays, through Storm's UMB export (an uncompressed tar of
    little-endian binary arrays and an ``index.json``).
    """
    import json
    import tarfile
    import tempfile

    import stormpy.io as sio

    options = sio.UmbExportOptions()
    options.compression = sio.CompressionMode.NO_COMPRESSION
    with tempfile.TemporaryDirectory(prefix="deepqsq-umb-") as tmp:
        archive = os.path.join(tmp, "model.umb")
        sio.export_to_umb(model, archive, options=options)
        with tarfile.open(archive) as tar:
            files = {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}
    index = json.loads(files["index.json"])
    version = index.get("format-version")
    if version != 1:
        raise ModelError(f"Storm's UMB export has format version {version!r}; this deepqsq reads version 1")
    return {"index": index, **{k: v for k, v in files.items() if k != "index.json"}}


def _bits(data: bytes, n: int) -> np.ndarray:
    """A UMB bit vector (64-bit little-endian words, least significant bit first)."""
    return np.unpackbits(np.frombuffer(data, dtype=np.uint8), bitorder="little")[:n].astype(bool)


def from_storm(model, source: str = "PRISM model") -> ExplicitMDP:
    """Convert a built stormpy sparse MDP or DTMC (arrays only, no per-state loop)."""
    if model.model_type.name not in _MODEL_TYPES:
        raise ModelError(f"{source}: model type {model.model_type} is not an MDP or DTMC")
    u = _umb_arrays(model)
    ts = u["index"]["transition-system"]
    n, n_choices = int(ts["#states"]), int(ts["#choices"])
    u64 = np.dtype("<u8")
    state_ptr = (
        np.frombuffer(u["state-to-choices.bin"], dtype=u64).astype(np.int64)
        if "state-to-choices.bin" in u
        else np.arange(n + 1, dtype=np.int64)
    )
    branch_ptr = np.frombuffer(u["choice-to-branches.bin"], dtype=u64).astype(np.int64)
    dst = np.frombuffer(u["branch-to-target.bin"], dtype=u64).astype(np.int64)
    prob = np.frombuffer(u["branch-to-probability.bin"], dtype="<f8").astype(np.float64)
    # Action names per choice: the command label; an unlabelled choice is "#k" after its
    # position k among its state's choices; a label naming two choices of one state "label#k".
    owner = np.repeat(np.arange(n), np.diff(state_ptr))
    k = np.arange(n_choices) - state_ptr[owner]
    if "actions/choices/values.bin" in u:
        code = np.frombuffer(u["actions/choices/values.bin"], dtype="<u4").astype(np.int64)
        ptr = np.frombuffer(u["actions/choices/string-mapping.bin"], dtype=u64).astype(np.int64)
        text = u["actions/choices/strings.bin"].decode()
        strings = [text[ptr[i] : ptr[i + 1]] for i in range(len(ptr) - 1)]
    else:
        code, strings = np.zeros(n_choices, dtype=np.int64), [""]
    unnamed = np.array([name == "" for name in strings])[code]
    order = np.lexsort((k, code, owner))
    dup = np.zeros(n_choices, dtype=bool)
    same = (owner[order][1:] == owner[order][:-1]) & (code[order][1:] == code[order][:-1])
    dup[order[1:][same]] = True
    # One integer key per name: (label code, -1) for "label", (code, k) for "#k" / "label#k".
    suffix = np.where(unnamed | dup, k, -1)
    key = code * (int(k.max(initial=0)) + 2) + suffix + 1
    uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    # Actions numbered by first appearance, as Storm lists the choices.
    by_first = np.argsort(first, kind="stable")
    rank = np.empty(len(uniq), dtype=np.int64)
    rank[by_first] = np.arange(len(uniq))
    choice_action = rank[inverse.ravel()]
    actions = []
    for j in by_first:
        c = int(first[j])
        label, extra = strings[int(code[c])], int(suffix[c])
        actions.append(label if extra < 0 else f"{label}#{extra}")
    counts = np.diff(branch_ptr)
    src = np.repeat(owner, counts)
    act = np.repeat(choice_action, counts)
    initial = _bits(u["state-is-initial.bin"], n).astype(np.float64)
    initial /= initial.sum()
    label_masks = {}
    for key, data in u.items():
        if key.startswith("annotations/aps/") and key.endswith("/states/values.bin"):
            name = key[len("annotations/aps/") : -len("/states/values.bin")]
            if name not in _BUILTIN_LABELS:
                label_masks[name] = _bits(data, n)
    labels = _label_sets(label_masks, n)
    try:
        return ExplicitMDP.from_arrays(actions, src, act, dst, prob, labels, initial, n, _state_names(model, n))
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None


def _label_sets(masks: dict[str, np.ndarray], n: int) -> list[frozenset[str]]:
    """Per state, the frozenset of labels (one shared object per distinct set)."""
    names = sorted(masks)
    if not names:
        return [frozenset()] * n
    matrix = np.stack([masks[name] for name in names], axis=1)
    uniq, inverse = np.unique(matrix, axis=0, return_inverse=True)
    sets = [frozenset(name for name, on in zip(names, row, strict=True) if on) for row in uniq]
    return [sets[i] for i in inverse.ravel()]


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
    looser than ``&`` (docs/paper.md, automata), so every operand is parenthesised;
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
