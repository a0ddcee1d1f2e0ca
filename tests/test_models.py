"""Explicit MDP models: validation, JSON format, sampling law, PRISM through stormpy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import EXPLICIT_DOC, needs_stormpy
from scipy import stats

from deepqsq.errors import ModelError
from deepqsq.models import explicit
from deepqsq.models.mdp import ExplicitMDP

DOC = EXPLICIT_DOC

QUBIT = (Path(__file__).parent / "data" / "prism" / "qubit.prism").read_text()
"""The model of issue 30 (labels with capitals)."""


def test_load_roundtrip(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(DOC))
    m = explicit.load(path)
    assert m.n_states == 3 and m.n_actions == 2
    assert m.labels[1] == {"goal"} and m.labels[0] == frozenset()
    assert m.available.tolist() == [[True, True], [True, False], [True, False]]
    assert m.successors(0, 1) == [(1, 0.7), (2, 0.3)]
    explicit.save(m, tmp_path / "out.json")
    again = explicit.load(tmp_path / "out.json")
    assert again.successors(0, 1) == m.successors(0, 1)
    assert again.labels == m.labels


def bad(**changes):
    doc = json.loads(json.dumps(DOC))
    for k, v in changes.items():
        if v is None:
            del doc[k]
        else:
            doc[k] = v
    return doc


@pytest.mark.parametrize(
    "doc, fragment",
    [
        (bad(format="x/1"), "format"),
        (bad(transitions=None), "missing key 'transitions'"),
        (bad(extra=1), "unknown key 'extra'"),
        (bad(transitions=[[0, 0, 0, 0.5], [1, 0, 1, 1.0]]), "sum to 0.5"),
        (bad(transitions=[[0, 0, 0, 1.5]]), "not in \\[0, 1\\]"),
        (bad(transitions=[[0, 3, 0, 1.0]]), "action 3 is out of range"),
        (bad(transitions=[[0, 0, -1, 1.0]]), "next state -1 is out of range"),
        (bad(transitions=[[0, 0, 2, 1.0], [2, 0, 2, 1.0]]), "state 1 has no action"),
        (bad(labels={"x": ["a"]}), "not a state index"),
        (bad(labels={"9": ["a"]}), "has no action"),
        (bad(initial_state="0"), "initial_state must be an integer"),
        (bad(actions=[]), "actions must be"),
        (bad(transitions=[[0, 0, 0]]), "must be \\[state, action, next_state, probability\\]"),
    ],
)
def test_bad_documents(doc, fragment):
    with pytest.raises(ModelError, match=fragment) as info:
        explicit.from_dict(doc)
    assert "\n" not in str(info.value)


def test_bad_files(tmp_path):
    with pytest.raises(ModelError, match="cannot read"):
        explicit.load(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{oops")
    with pytest.raises(ModelError, match="not valid JSON"):
        explicit.load(tmp_path / "x.json")


def test_sampling_follows_the_law():
    m = explicit.from_dict(DOC)
    rng = np.random.default_rng(0)
    n = 20000
    nxt = m.sample_next(np.zeros(n, dtype=int), np.ones(n, dtype=int), rng.random(n))
    counts = np.bincount(nxt, minlength=3)
    assert counts[0] == 0
    assert stats.chisquare(counts[1:], [0.7 * n, 0.3 * n]).pvalue > 1e-3
    one = [m.sample_next_one(0, 1, u) for u in rng.random(2000)]
    assert set(one) == {1, 2}
    # u at the very top of [0, 1) never overruns the successor list.
    assert m.sample_next(np.array([0]), np.array([1]), np.array([1 - 1e-16]))[0] == 2


def test_duplicate_transitions_are_summed():
    m = ExplicitMDP.from_transitions(["a"], [(0, 0, 0, 0.5), (0, 0, 0, 0.5)], [[]], 0)
    assert m.successors(0, 0) == [(0, 1.0)]


@needs_stormpy
def test_prism_load_matches_explicit(tmp_path):
    from deepqsq.models import prism

    path = tmp_path / "m.prism"
    path.write_text(
        """mdp
module m
  s : [0..2] init 0;
  [left] s=0 -> 1:(s'=0);
  [right] s=0 -> 0.7:(s'=1) + 0.3:(s'=2);
  [] s=1 -> 1:(s'=1);
  [] s=2 -> 1:(s'=2);
endmodule
label "goal" = s=1;
label "unsafe" = s=2;
"""
    )
    m = prism.load(path)
    assert m.n_states == 3
    assert set(m.actions) == {"left", "right", "#0"}
    assert m.labels[1] == {"goal"} and m.labels[2] == {"unsafe"}
    right = m.actions.index("right")
    assert m.successors(0, right) == [(1, 0.7), (2, 0.3)]
    text = prism.to_prism(m)
    (tmp_path / "back.prism").write_text(text)
    again = prism.load(tmp_path / "back.prism")
    assert again.n_states == 3 and again.labels == m.labels


@needs_stormpy
def test_prism_errors(tmp_path):
    from deepqsq.models import prism

    with pytest.raises(ModelError, match="no such file"):
        prism.load(tmp_path / "none.prism")
    (tmp_path / "bad.prism").write_text("mdp\nmodule m\n s : [0..1] init 0;\n [] s=0 -> 0.5:(s'=1);\nendmodule\n")
    with pytest.raises(ModelError) as info:
        prism.load(tmp_path / "bad.prism")
    assert "\n" not in str(info.value)


def test_non_ascii_digit_label_key():
    doc = dict(EXPLICIT_DOC, labels={"²": ["a"]})
    with pytest.raises(ModelError, match="not a state index"):
        explicit.from_dict(doc)


@needs_stormpy
def test_prism_constants(tmp_path):
    from deepqsq.models import prism

    path = tmp_path / "c.prism"
    path.write_text(
        "dtmc\nconst double p;\nconst int N;\nmodule m\n  s : [0..N] init 0;\n"
        "  [] s<N -> p:(s'=s+1) + (1-p):(s'=s);\n  [] s=N -> 1:(s'=s);\nendmodule\nlabel \"goal\" = s=N;\n"
    )
    m = prism.load(path, constants="p=0.3,N=3")
    assert m.n_states == 4 and dict(m.successors(0, 0)) == pytest.approx({0: 0.7, 1: 0.3})
    with pytest.raises(ModelError, match="undefined constants N, p"):
        prism.load(path)
    with pytest.raises(ModelError, match="not an undefined constant"):
        prism.load(path, constants="q=1")
    with pytest.raises(ModelError, match="not a valid value"):
        prism.load(path, constants="p=x,N=3")


def _reference_conversion(built):
    """The built Storm model read one state and choice at a time (stormpy's object API):
    the slow reference the array-based loader must agree with."""
    M = built.transition_matrix
    labels_of = built.choice_labeling if built.has_choice_labeling() else None
    out = {}
    for state in built.states:
        seen = set()
        for k, action in enumerate(state.actions):
            choice = M.get_row_group_start(state.id) + k
            names = sorted(labels_of.get_labels_of_choice(choice)) if labels_of else []
            name = ",".join(names) if names else f"#{k}"
            if name in seen:
                name = f"{name}#{k}"
            seen.add(name)
            for tr in action.transitions:
                out[(state.id, name, int(tr.column))] = out.get((state.id, name, int(tr.column)), 0.0) + float(tr.value)
    labels = [sorted(set(built.labeling.get_labels_of_state(s)) - {"init", "deadlock"}) for s in range(built.nr_states)]
    return out, labels, sorted(built.initial_states)


# Label names of every shape PRISM allows: a letter or "_" first, then letters, digits and
# "_". Storm's UMB export stores an upper-case letter as 0xHH ("Rone" as "0x52one"), so
# "a0x41" is a name that merely looks escaped.
LABEL_SHAPES = ["goal", "Goal", "A", "_X", "x_1", "aB3", "Z9_z", "__", "_", "a0x41", "ALL_CAPS_9", "init2"]


def _shapes_program(kind: str) -> str:
    labels = "\n".join(
        f'label "{name}" = {cond};'
        for name, cond in zip(
            LABEL_SHAPES,
            ["x=4", "x=1 | x=3", "y", "x<2", "x=0 & !y", "x>0", "x=2", "y & x=3", "false", "x=4 & y", "true", "x!=2"],
            strict=True,
        )
    )
    mdp = kind == "mdp"
    return f"""{kind}
module m
  x : [0..4] init 0;
  [a] x<4 -> 0.5:(x'=x+1) + 0.5:(x'=x);
  {"[a] x<3 -> (x'=x+2);" if mdp else ""}
  [] x=4 -> 0.3:(x'=0) + 0.7:(x'=1);
  {"[] x=4 -> (x'=2);" if mdp else ""}
  {"[b] x<4 -> (x'=x);" if mdp else ""}
  {"[Go_1] x=2 -> 0.25:(x'=0) + 0.75:(x'=3);" if mdp else ""}
  {"[aB3] x=1 -> (x'=4);" if mdp else "[aB3] x=1 -> 0.5:(x'=4) + 0.5:(x'=0);"}
  {"[_Z] x=3 -> (x'=1);" if mdp else ""}
endmodule
module n
  y : bool init false;
  {"[b] true -> (y'=!y);" if mdp else ""}
  [a] true -> (y'=!y);
  [aB3] true -> (y'=true);
endmodule
{labels}
"""


def _build(path):
    import stormpy

    options = stormpy.BuilderOptions()
    options.set_build_all_labels()
    options.set_build_choice_labels(True)
    options.set_build_state_valuations(True)
    return stormpy.build_model(stormpy.parse_prism_program(str(path)), options=options)


@needs_stormpy
@pytest.mark.parametrize("kind", ["mdp", "dtmc"])
def test_prism_arrays_match_the_object_api(tmp_path, kind):
    from deepqsq.models import prism

    # Unlabelled commands, a label naming two choices of one state, synchronisation, a
    # Boolean and an integer variable, several labels per state, labels and actions with
    # upper case, digits and underscores; in the DTMC, a state where two commands with
    # different labels are enabled (one choice with two labels).
    path = tmp_path / "m.prism"
    path.write_text(_shapes_program(kind))
    built = _build(path)
    ref, ref_labels, ref_init = _reference_conversion(built)
    m = prism.load(path)
    ours = {}
    for s, a, d, p in zip(m.src, m.act, m.dst, m.prob):
        ours[(int(s), m.actions[a], int(d))] = float(p)
    assert ours.keys() == ref.keys()
    assert all(ours[k] == pytest.approx(ref[k]) for k in ref)
    assert [sorted(lab) for lab in m.labels] == ref_labels
    assert list(np.flatnonzero(m.initial)) == ref_init
    assert m.name(0).startswith("[") and "x=0" in m.name(0) and "!y" in m.name(0)
    # Every label under Storm's own name, state by state, including "_" (false everywhere).
    assert m.declared == set(LABEL_SHAPES) == set(built.labeling.get_labels()) - {"init", "deadlock"}
    for name in LABEL_SHAPES:
        assert [s for s in range(m.n_states) if name in m.labels[s]] == list(built.labeling.get_states(name))
    assert "_" not in m.propositions
    names = {part for a in m.actions for part in a.split("#")[0].split(",") if part}
    assert names == set(built.choice_labeling.get_labels())
    if kind == "mdp":
        assert {"Go_1", "aB3", "_Z", "a#1"} <= set(m.actions)
    else:
        assert "a,aB3" in m.actions  # x=1: [a] and [aB3] both enabled, one DTMC choice


@needs_stormpy
def test_prism_game_refused_before_building(tmp_path, monkeypatch):
    import stormpy

    from deepqsq.models import prism

    def no_build(*args, **kwargs):
        raise AssertionError("the model was built")

    monkeypatch.setattr(stormpy, "build_model", no_build)
    (tmp_path / "g.prism").write_text(
        "smg\nplayer p1\n  m1\nendplayer\nplayer p2\n  m2\nendplayer\n"
        "module m1\n  x : [0..1] init 0;\n  [a] x=0 -> (x'=1);\nendmodule\n"
        "module m2\n  y : [0..1] init 0;\n  [b] y=0 -> (y'=1);\nendmodule\n"
    )
    with pytest.raises(ModelError, match="model type SMG is not an MDP or DTMC"):
        prism.load(tmp_path / "g.prism")


@needs_stormpy
def test_prism_iff_is_explained(tmp_path, capfd):
    from deepqsq.models import prism

    path = tmp_path / "iff.prism"
    path.write_text(
        "mdp\nmodule m\n  x : bool init false;\n  y : bool init false;\n"
        "  [a] true -> (x'=!x);\n  [b] true -> (y'=!y);\nendmodule\nlabel \"same\" = x <=> y;\n"
    )
    with pytest.raises(ModelError) as info:
        prism.load(path)
    message = str(info.value)
    assert "\n" not in message and "line 8" in message and "'<=>'" in message and "(a) = (b)" in message
    assert "ERROR" not in capfd.readouterr().err  # Storm's own log line is silenced
    # The suggested rewrite loads and means the same.
    path.write_text(path.read_text().replace("x <=> y", "(x) = (y)"))
    m = prism.load(path)
    assert sum("same" in lab for lab in m.labels) == 2


def _tampered(monkeypatch, change):
    """Make ``prism.load`` read UMB arrays that ``change(arrays)`` has altered."""
    from deepqsq.models import prism

    real = prism._umb_arrays

    def fake(model, source):
        u = real(model, source)
        change(u)
        return u

    monkeypatch.setattr(prism, "_umb_arrays", fake)


def _flip_bit(data: bytes, i: int) -> bytes:
    out = bytearray(data)
    out[i // 8] ^= 1 << (i % 8)
    return bytes(out)


def _move_label(u):
    """State 2 gains "Goal" (stored as "0x47oal" in the export)."""
    key = "annotations/aps/0x47oal/states/values.bin"
    u[key] = _flip_bit(u[key], 2)


def _rename_label(u):
    u["index"]["annotations"]["aps"]["0x47oal"]["alias"] = "Gaol"


def _move_start(u):
    u["state-is-initial.bin"] = _flip_bit(u["state-is-initial.bin"], 1)


def _branches(u):
    ptr = np.frombuffer(u["choice-to-branches.bin"], "<u8").astype(int)
    prob = np.frombuffer(u["branch-to-probability.bin"], "<f8").copy()
    # The first choice with two different probabilities.
    c = next(c for c in range(len(ptr) - 1) if len(set(prob[ptr[c] : ptr[c + 1]])) > 1)
    return ptr[c], prob


def _swap_probabilities(u):
    b, prob = _branches(u)
    prob[[b, b + 1]] = prob[[b + 1, b]]
    u["branch-to-probability.bin"] = prob.tobytes()


def _swap_actions(u):
    """Two choices of one state exchange their action labels (sums stay valid)."""
    code = np.frombuffer(u["actions/choices/values.bin"], "<u4").copy()
    ptr = np.frombuffer(u["state-to-choices.bin"], "<u8").astype(int)
    s = next(s for s in range(len(ptr) - 1) if len(set(code[ptr[s] : ptr[s + 1]])) > 1)
    lo = ptr[s]
    j = next(j for j in range(lo + 1, ptr[s + 1]) if code[j] != code[lo])
    code[[lo, j]] = code[[j, lo]]
    u["actions/choices/values.bin"] = code.tobytes()


def _drop_aliases(u):
    for meta in u["index"]["annotations"]["aps"].values():
        del meta["alias"]


@needs_stormpy
@pytest.mark.parametrize(
    "change, fragment",
    [
        (_move_label, "state 2 .*: label 'Goal' is unset in Storm's labeling, set in the import"),
        (_rename_label, "the import's labels are not Storm's: it lacks 'Goal' and has 'Gaol' instead"),
        (_move_start, "state 1 .*: not an initial state in Storm's model, one in the import"),
        (
            _swap_probabilities,
            r"state \d+ .*: choice 'Go_1' goes to state \d+ with probability 0.25 in Storm's model, 0.75",
        ),
        (_swap_actions, "state 0 .*: choice 'a' goes to state"),
        # Without aliases the keys are decoded, but "a0x41" (a name, not an escape) decodes to "aA".
        (_drop_aliases, "it lacks 'a0x41' and has 'aA' instead"),
    ],
)
def test_prism_self_check_names_the_first_difference(tmp_path, monkeypatch, change, fragment):
    from deepqsq.models import prism

    path = tmp_path / "m.prism"
    path.write_text(_shapes_program("mdp"))
    prism.load(path)  # the untouched export passes
    _tampered(monkeypatch, change)
    with pytest.raises(ModelError, match=fragment) as info:
        prism.load(path)
    assert "\n" not in str(info.value) and "import self-check" in str(info.value)


@needs_stormpy
def test_prism_labels_without_aliases_are_decoded(tmp_path, monkeypatch):
    from deepqsq.models import prism

    path = tmp_path / "q.prism"
    path.write_text(QUBIT)
    _tampered(monkeypatch, _drop_aliases)
    assert prism.load(path).declared == {"Rzero", "Rone"}


@needs_stormpy
def test_prism_labels_storm_cannot_export(tmp_path, capfd):
    from deepqsq.models import prism

    path = tmp_path / "c.prism"
    path.write_text(
        'mdp\nmodule m\n  s : [0..2];\n  [] true -> (s\'=2);\nendmodule\nlabel "aA" = s=1;\nlabel "a0x41" = s=2;\n'
    )
    with pytest.raises(ModelError, match="labels 'a0x41' and 'aA' are both stored as 'a0x41': rename one"):
        prism.load(path)
    assert "ERROR" not in capfd.readouterr().err


def test_from_arrays_presorted_input_gives_the_same_model():
    from deepqsq.models.random import random_mdp

    rng = np.random.default_rng(5)
    m = random_mdp(rng, 40, ["a", "b"])
    arrays = [m.src.copy(), m.act.copy(), m.dst.copy(), m.prob.copy()]
    order = rng.permutation(len(m.src))
    shuffled = ExplicitMDP.from_arrays(m.actions, *(x[order] for x in arrays), m.labels, m.initial, m.n_states)
    presorted = ExplicitMDP.from_arrays(m.actions, *arrays, list(m.labels), m.initial, m.n_states)
    for a, b in ((shuffled, m), (presorted, m)):
        for x, y in ((a.src, b.src), (a.act, b.act), (a.dst, b.dst), (a.prob, b.prob)):
            assert x.tolist() == y.tolist()
        assert a.labels == b.labels
    # The caller's arrays are copied (and stay writable) unless handed over with copy=False.
    assert all(x.flags.writeable for x in arrays) and presorted.src is not arrays[0]
    owned = ExplicitMDP.from_arrays(m.actions, *arrays, m.labels, m.initial, m.n_states, copy=False)
    assert owned.src is arrays[0] and not arrays[0].flags.writeable
    # Repeated triples are summed on either path.
    twice = ExplicitMDP.from_arrays(["go"], [0, 0], [0, 0], [0, 0], [0.5, 0.5], [[]], 0, 1)
    assert twice.successors(0, 0) == [(0, 1.0)]


def test_explicit_declared_propositions(tmp_path):
    m = explicit.from_dict(DOC)
    assert m.declared == {"goal", "unsafe"} and m.propositions == {"goal", "unsafe"}
    assert "propositions" not in explicit.to_dict(m)
    m = explicit.from_dict(dict(DOC, propositions=["crash", "goal"]))
    assert m.declared == {"crash", "goal", "unsafe"} and m.propositions == {"goal", "unsafe"}
    explicit.save(m, tmp_path / "m.json")
    assert json.loads((tmp_path / "m.json").read_text())["propositions"] == ["crash", "goal", "unsafe"]
    assert explicit.load(tmp_path / "m.json").declared == m.declared
    for bad_value, fragment in (
        ("crash", "must be a list"),
        (["a", "a"], "unique"),
        ([""], "non-empty"),
        ([1], "list"),
    ):
        with pytest.raises(ModelError, match=fragment):
            explicit.from_dict(dict(DOC, propositions=bad_value))
    # Built in code: nothing declared unless given, and what is declared covers every label.
    assert ExplicitMDP.from_transitions(["a"], [(0, 0, 0, 1.0)], [["p"]], 0).declared is None
    with pytest.raises(ModelError, match="proposition 'p' is not declared"):
        ExplicitMDP.from_transitions(["a"], [(0, 0, 0, 1.0)], [["p"]], 0, declared=["q"])


@needs_stormpy
def test_prism_declares_every_label(tmp_path):
    from deepqsq.models import prism

    m = explicit.from_dict(dict(DOC, propositions=["crash"]))
    text = prism.to_prism(m)
    assert 'label "crash" = false;' in text
    (tmp_path / "m.prism").write_text(text)
    back = prism.load(tmp_path / "m.prism")
    assert back.declared == {"crash", "goal", "unsafe"} and back.propositions == {"goal", "unsafe"}
