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
