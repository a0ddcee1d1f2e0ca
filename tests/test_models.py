"""Explicit MDP models: validation, JSON format, sampling law, PRISM through stormpy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EXPLICIT_DOC, needs_stormpy
from scipy import stats

from deepqsq.errors import ModelError
from deepqsq.models import explicit
from deepqsq.models.mdp import ExplicitMDP

DOC = EXPLICIT_DOC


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
            name = "+".join(names) if names else f"#{k}"
            if name in seen:
                name = f"{name}#{k}"
            seen.add(name)
            for tr in action.transitions:
                out[(state.id, name, int(tr.column))] = out.get((state.id, name, int(tr.column)), 0.0) + float(tr.value)
    labels = [sorted(set(built.labeling.get_labels_of_state(s)) - {"init", "deadlock"}) for s in range(built.nr_states)]
    return out, labels, sorted(built.initial_states)


@needs_stormpy
@pytest.mark.parametrize("kind", ["mdp", "dtmc"])
def test_prism_arrays_match_the_object_api(tmp_path, kind):
    import stormpy

    from deepqsq.models import prism

    # Unlabelled commands, a label naming two choices of one state, synchronisation, a
    # Boolean and an integer variable, several labels per state.
    text = f"""{kind}
module m
  x : [0..4] init 0;
  [a] x<4 -> 0.5:(x'=x+1) + 0.5:(x'=x);
  {"[a] x<3 -> (x'=x+2);" if kind == "mdp" else ""}
  [] x=4 -> 0.3:(x'=0) + 0.7:(x'=1);
  {"[] x=4 -> (x'=2);" if kind == "mdp" else ""}
  {"[b] x<4 -> (x'=x);" if kind == "mdp" else ""}
endmodule
module n
  y : bool init false;
  {"[b] true -> (y'=!y);" if kind == "mdp" else ""}
  [a] true -> (y'=!y);
endmodule
label "goal" = x=4;
label "odd" = x=1 | x=3;
label "flag" = y;
"""
    path = tmp_path / "m.prism"
    path.write_text(text)
    options = stormpy.BuilderOptions()
    options.set_build_all_labels()
    options.set_build_choice_labels(True)
    built = stormpy.build_model(stormpy.parse_prism_program(str(path)), options=options)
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
