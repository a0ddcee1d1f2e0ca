"""PRISM models through stormpy (the ``prism`` extra: ``pip install 'deepqsq[prism]'``).

A PRISM MDP (or DTMC, read as an MDP with one action) is built with Storm's sparse
engine and turned into an :class:`~deepqsq.models.mdp.ExplicitMDP`:

* states are Storm's state indices; the initial distribution is uniform over Storm's
  initial states;
* propositions are the PRISM labels (``label "goal" = ...;``) under Storm's own names,
  except Storm's built-in ``init`` and ``deadlock``; every label is declared
  (``ExplicitMDP.declared``), also one that holds in no state;
* actions are the command labels (``[left] ...``); an unlabelled choice is named
  ``#k`` after its position among the state's choices, and a label that names two
  choices of one state is disambiguated as ``label#k`` (every choice but the first).
  A DTMC state where commands with different labels are enabled has one choice with
  several labels: it is named by them, sorted and joined with ``,`` (``a,b``).

Every conversion is checked against Storm's model through stormpy's object API before
it is returned (:func:`self_check`); a difference is a :class:`ModelError`.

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


def _umb_arrays(model, source: str) -> dict:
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
        try:
            with _quiet_storm():
                sio.export_to_umb(model, archive, options=options)
        except Exception as exc:
            why = f"{_first_line(exc)}{_clash(model)}"
            raise ModelError(f"{source}: Storm cannot export the built model: {why}") from None
        with tarfile.open(archive) as tar:
            files = {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}
    index = json.loads(files["index.json"])
    version = index.get("format-version")
    if version != 1:
        raise ModelError(f"Storm's UMB export has format version {version!r}; this deepqsq reads version 1")
    return {"index": index, **{k: v for k, v in files.items() if k != "index.json"}}


def _escape(name: str) -> str:
    """A label's key in Storm's UMB export: an upper-case letter ``A`` is stored as ``0x41``."""
    return re.sub(r"[A-Z]", lambda m: f"0x{ord(m.group()):02x}", name)


def _unescape(key: str) -> str:
    """The label name of a UMB key without an alias (``0x52one`` is ``Rone``). Ambiguous
    where a name itself contains ``0x`` and two hex digits; the names are checked
    against Storm's labeling afterwards.
    """
    return re.sub(r"0x([0-9a-f]{2})", lambda m: chr(int(m.group(1), 16)), key)


def _clash(model) -> str:
    """Why Storm's export may have failed: two labels stored under one key."""
    keys: dict[str, str] = {}
    for name in sorted(model.labeling.get_labels()):
        other = keys.setdefault(_escape(name), name)
        if other != name:
            return f" (labels {other!r} and {name!r} are both stored as {_escape(name)!r}: rename one)"
    return ""


def _bits(data: bytes, n: int) -> np.ndarray:
    """A UMB bit vector (64-bit little-endian words, least significant bit first)."""
    return np.unpackbits(np.frombuffer(data, dtype=np.uint8), bitorder="little")[:n].astype(bool)


def _state_labels(u: dict, n: int, source: str) -> dict[str, np.ndarray]:
    """The PRISM labels (Storm's own names: the alias of each UMB key) and their states."""
    masks = {}
    for key, meta in u["index"].get("annotations", {}).get("aps", {}).items():
        data = u.get(f"annotations/aps/{key}/states/values.bin")
        if data is None:
            continue  # not a state annotation
        alias = meta.get("alias") if isinstance(meta, dict) else None
        name = alias if isinstance(alias, str) and alias else _unescape(key)
        if name in masks:
            raise ModelError(f"{source}: Storm's UMB export names two labels {name!r}")
        if name not in _BUILTIN_LABELS:
            masks[name] = _bits(data, n)
    return masks


def _strings(u: dict, base: str) -> list[str]:
    ptr = np.frombuffer(u[f"{base}/string-mapping.bin"], dtype="<u8").astype(np.int64)
    text = u[f"{base}/strings.bin"]
    return [text[ptr[i] : ptr[i + 1]].decode() for i in range(len(ptr) - 1)]


def _choice_actions(u: dict, state_ptr: np.ndarray, n: int, n_choices: int) -> tuple[list[str], np.ndarray]:
    """Action names and the action of every choice (see the module docstring).

    A choice's name is its command label (several labels of a DTMC choice, joined by
    ``,``, as Storm's export writes them); an unlabelled choice is ``#k`` after its
    position ``k`` among its state's choices, and a label naming two choices of one state
    is ``label#k`` for every choice but the first. Actions are numbered by first appearance,
    in Storm's order of choices.
    """
    owner = np.repeat(np.arange(n), np.diff(state_ptr))
    k = np.arange(n_choices) - state_ptr[owner]
    if "actions/choices/values.bin" in u:
        code = np.frombuffer(u["actions/choices/values.bin"], dtype="<u4").astype(np.int64)
        strings = _strings(u, "actions/choices")
    else:
        code, strings = np.zeros(n_choices, dtype=np.int64), [""]
    unnamed = np.array([name == "" for name in strings])[code]
    order = np.lexsort((k, code, owner))
    dup = np.zeros(n_choices, dtype=bool)
    same = (owner[order][1:] == owner[order][:-1]) & (code[order][1:] == code[order][:-1])
    dup[order[1:][same]] = True
    # One integer key per name: (label code, -1) for "label", (code, k) for "#k" / "label#k".
    suffix = np.where(unnamed | dup, k, -1)
    width = int(k.max(initial=0)) + 2
    key = code * width + suffix + 1
    span = len(strings) * width
    if span <= 4 * n_choices + 4096:  # a small key range: first appearances without sorting
        first = np.full(span, n_choices, dtype=np.int64)
        np.minimum.at(first, key, np.arange(n_choices))
        used = np.flatnonzero(first < n_choices)
        used = used[np.argsort(first[used], kind="stable")]
        rank = np.empty(span, dtype=np.int64)
        rank[used] = np.arange(len(used))
        choice_action = rank[key]
        firsts = first[used]
    else:
        uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        by_first = np.argsort(first, kind="stable")
        rank = np.empty(len(uniq), dtype=np.int64)
        rank[by_first] = np.arange(len(uniq))
        choice_action = rank[inverse.ravel()]
        firsts = first[by_first]
    actions = []
    for c in firsts:
        label, extra = strings[int(code[c])], int(suffix[c])
        actions.append(label if extra < 0 else f"{label}#{extra}")
    return actions, choice_action


def from_storm(model, source: str = "PRISM model") -> ExplicitMDP:
    """Convert a built stormpy sparse MDP or DTMC (arrays only, no per-state loop).

    Every conversion is checked against Storm's own objects before it is returned
    (:func:`self_check`): the labels' names and states, the initial states, and the
    choices of a seeded sample of states.

    Raises:
        ModelError: If the model is not an MDP or DTMC, Storm cannot export it, or the
            conversion differs from Storm's model (naming the first difference).

    """
    if model.model_type.name not in _MODEL_TYPES:
        raise ModelError(f"{source}: model type {model.model_type} is not an MDP or DTMC")
    u = _umb_arrays(model, source)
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
    prob = np.frombuffer(u["branch-to-probability.bin"], dtype="<f8")
    actions, choice_action = _choice_actions(u, state_ptr, n, n_choices)
    counts = np.diff(branch_ptr)
    src = np.repeat(np.repeat(np.arange(n), np.diff(state_ptr)), counts)
    act = np.repeat(choice_action, counts)
    initial = _bits(u["state-is-initial.bin"], n).astype(np.float64)
    initial /= initial.sum()
    label_masks = _state_labels(u, n, source)
    _same_names(source, "labels", set(label_masks), set(model.labeling.get_labels()) - _BUILTIN_LABELS)
    used = {part for a in actions if not a.startswith("#") for part in a.split("#")[0].split(",")}
    storm_actions = set(model.choice_labeling.get_labels()) if model.has_choice_labeling() else set()
    _same_names(source, "action labels", used, storm_actions)
    labels = _label_sets(label_masks, n)
    try:
        ours = ExplicitMDP.from_arrays(
            actions, src, act, dst, prob, labels, initial, n, _state_names(model, n), declared=label_masks, copy=False
        )
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None
    self_check(model, ours, source)
    return ours


def _same_names(source: str, what: str, ours: set[str], storm: set[str]) -> None:
    if ours != storm:
        missing, extra = sorted(storm - ours), sorted(ours - storm)
        parts = ([f"lacks {', '.join(map(repr, missing))}"] if missing else []) + (
            [f"has {', '.join(map(repr, extra))} instead"] if extra else []
        )
        raise ModelError(f"{source}: import self-check: the import's {what} are not Storm's: it {' and '.join(parts)}")


SELF_CHECK_STATES = 1000
"""How many states' choices :func:`self_check` compares with Storm's (all, if fewer)."""
SELF_CHECK_SEED = 20250530
"""The seed of the states :func:`self_check` samples (the same sample at every load)."""


def _first_difference(ours: np.ndarray, storm: np.ndarray) -> tuple[int, bool]:
    """The first state in one sorted state set but not the other, and whether Storm's has it."""
    s = int(np.setxor1d(ours, storm)[0])
    return s, bool(np.isin(s, storm))


def _set_bits(bits) -> np.ndarray:
    """The set positions of a Storm BitVector, as an int64 array."""
    return np.fromiter(bits, dtype=np.int64, count=bits.get_number_of_set_bits())


def self_check(model, ours: ExplicitMDP, source: str = "PRISM model") -> None:
    """Compare a conversion with the built Storm model it came from, through stormpy's
    object API (independent of the UMB arrays the conversion reads).

    Checked: the number of states and of choices; every label's set of states, on all
    states (Storm's ``labeling``); the initial states; and for a seeded sample of
    :data:`SELF_CHECK_STATES` states (all if fewer) plus the initial states, every choice:
    its action name (the rule of the module docstring, applied to Storm's choice labels)
    and its successors with their probabilities, exactly.

    Raises:
        ModelError: Naming the first state that differs and what differs there.

    """
    where = f"{source}: import self-check"
    n = model.nr_states
    if ours.n_states != n:
        raise ModelError(f"{where}: the import has {ours.n_states} states, Storm's model {n}")
    sa = ours.src * ours.n_actions + ours.act
    n_pairs = int(np.count_nonzero(sa[1:] != sa[:-1])) + 1 if len(sa) else 0
    if n_pairs != model.nr_choices:
        raise ModelError(
            f"{where}: the import has {n_pairs} state-action pairs, Storm's model {model.nr_choices} choices"
        )
    # Labels, on every state.
    ids = np.fromiter(map(id, ours.labels), dtype=np.uint64, count=n)
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    distinct = [ours.labels[i] for i in first]
    for name in sorted(ours.declared or ()):
        has = np.array([name in lab for lab in distinct], dtype=bool)[inverse.ravel()]
        theirs = _set_bits(model.labeling.get_states(name))
        mine = np.flatnonzero(has)
        if not np.array_equal(mine, theirs):
            s, storm_has = _first_difference(mine, theirs)
            raise ModelError(
                f"{where}: state {s} {ours.name(s)}: label {name!r} is {'set' if storm_has else 'unset'} in Storm's "
                f"labeling, {'unset' if storm_has else 'set'} in the import"
            )
    # Initial states.
    start = np.flatnonzero(ours.initial > 0)
    storm_start = np.array(sorted(int(s) for s in model.initial_states), dtype=np.int64)
    if not np.array_equal(start, storm_start):
        s, is_initial = _first_difference(start, storm_start)
        raise ModelError(
            f"{where}: state {s} {ours.name(s)}: {'an' if is_initial else 'not an'} initial state in Storm's model, "
            f"{'not one' if is_initial else 'one'} in the import"
        )
    if not np.allclose(ours.initial[start], 1.0 / len(start), rtol=0, atol=1e-12):
        raise ModelError(f"{where}: the initial distribution is not uniform over Storm's initial states")
    # Choices of a sample of states.
    rng = np.random.default_rng(SELF_CHECK_SEED)
    sample = rng.choice(n, size=min(n, SELF_CHECK_STATES), replace=False) if n > SELF_CHECK_STATES else np.arange(n)
    matrix = model.transition_matrix
    choice_labels = model.choice_labeling if model.has_choice_labeling() else None
    bounds = np.searchsorted(ours.src, np.arange(n + 1))
    for s in np.union1d(sample, storm_start).tolist():
        expected: dict[str, dict[int, float]] = {}
        for k, row in enumerate(range(matrix.get_row_group_start(s), matrix.get_row_group_end(s))):
            names = sorted(choice_labels.get_labels_of_choice(row)) if choice_labels is not None else []
            name = ",".join(names) if names else f"#{k}"
            if name in expected:
                name = f"{name}#{k}"
            expected[name] = {int(e.column): float(e.value) for e in matrix.get_row(row) if float(e.value) != 0.0}
        got: dict[str, dict[int, float]] = {}
        lo, hi = bounds[s], bounds[s + 1]
        for a, d, p in zip(ours.act[lo:hi].tolist(), ours.dst[lo:hi].tolist(), ours.prob[lo:hi].tolist(), strict=True):
            got.setdefault(ours.actions[a], {})[d] = p
        if got != expected:
            raise ModelError(f"{where}: state {s} {ours.name(s)}: {_choice_difference(expected, got)}")


def _choice_difference(storm: dict[str, dict[int, float]], ours: dict[str, dict[int, float]]) -> str:
    for name, row in storm.items():
        if name not in ours:
            return f"Storm's model has a choice {name!r} that the import lacks"
        if ours[name] != row:
            d = next(d for d in sorted(set(row) | set(ours[name])) if row.get(d) != ours[name].get(d))
            return (
                f"choice {name!r} goes to state {d} with probability {row.get(d, 0.0)!r} in Storm's model, "
                f"{ours[name].get(d, 0.0)!r} in the import"
            )
    extra = next(name for name in ours if name not in storm)
    return f"the import has an action {extra!r} that Storm's model does not offer there"


def _label_sets(masks: dict[str, np.ndarray], n: int) -> list[frozenset[str]]:
    """Per state, the frozenset of labels (one shared object per distinct set)."""
    names = sorted(masks)
    if not names:
        return [frozenset()] * n
    if len(names) <= 20:  # each state's labels as one integer code, sets made per code used
        code = np.zeros(n, dtype=np.int64)
        for i, name in enumerate(names):
            code |= masks[name].astype(np.int64) << i
        used = np.flatnonzero(np.bincount(code, minlength=1 << len(names)))
        table = [frozenset()] * (1 << len(names))
        for c in used.tolist():
            table[c] = frozenset(name for i, name in enumerate(names) if (c >> i) & 1)
        return [table[c] for c in code.tolist()]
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
            so that formulas over them can be checked; the model's declared labels
            (``ExplicitMDP.declared``) are written in any case.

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
    for prop in sorted(model.propositions | (model.declared or frozenset()) | set(propositions)):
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
