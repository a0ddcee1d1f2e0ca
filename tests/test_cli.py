"""The command line: outputs, one-line errors with exit status 2, warnings."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import spot
from conftest import EXPLICIT_DOC, needs_stormpy

from deepqsq.cli import main

MODEL = EXPLICIT_DOC


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_pmax_default_is_example1(capsys):
    code, out, err = run(capsys, "pmax", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["env"] == "deepqsq/SafeAbsorbingGrid-v0" and data["pmax"] == pytest.approx(1.0)
    assert {"pmax", "states", "product_states"} <= set(data)


def test_pmax_per_state_text(capsys):
    code, out, _ = run(capsys, "pmax", "--env-kwargs", '{"stochastic": true}', "--per-state")
    assert code == 0
    assert "0.973333" in out and "0.8000" in out and "#" in out


def test_pmax_explicit_file_and_warnings(capsys, tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(MODEL))
    code, out, err = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", "F goal", "--json", "--per-state")
    data = json.loads(out)
    assert code == 0 and data["pmax"] == pytest.approx(0.7) and data["per_state"]["1"] == 1.0
    # A label the file declares but no state carries: a warning, and the answer.
    path.write_text(json.dumps(dict(MODEL, propositions=["nowhere"])))
    code, out, err = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", "F nowhere")
    assert code == 0
    lines = err.strip().splitlines()
    assert any("never produces nowhere" in ln for ln in lines)
    assert any("Pmax = 0" in ln for ln in lines)
    assert all(ln.startswith("deepqsq: warning:") for ln in lines)


def test_pmax_undeclared_proposition_is_an_error(capsys, tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(MODEL))
    code, out, err = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", "F gaol & G !nowhere")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("deepqsq: error: the formula uses 'gaol' (did you mean 'goal'?), 'nowhere', which ")
    assert err.rstrip().endswith("does not declare (its labels: goal, unsafe)")
    # A model without declared labels (a grid) keeps the warning.
    code, _, err = run(capsys, "pmax", "--formula", "F nowhere")
    assert code == 0 and "never produces nowhere" in err


@needs_stormpy
def test_pmax_prism_labels_with_capitals(capsys, tmp_path):
    """Issue 30: PRISM labels with upper-case letters kept their escaped UMB keys."""
    from pathlib import Path

    path = Path(__file__).parent / "data" / "prism" / "qubit.prism"
    for formula in ("(G F Rzero) & (G F Rone)", "F Rzero"):
        code, out, err = run(capsys, "pmax", "--env", f"prism:{path}", "--formula", formula, "--json")
        assert code == 0 and err == "" and json.loads(out)["pmax"] == 1.0
    code, out, err = run(capsys, "pmax", "--env", f"prism:{path}", "--formula", "F rzero")
    assert code == 2 and "'rzero' (did you mean 'Rzero'?)" in err and "(its labels: Rone, Rzero)" in err


def test_pmax_label_spot_reads_as_operators(capsys, tmp_path):
    """Spot reads a bare label "Fork" as F(ork): the error says so and how to quote it."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(dict(MODEL, labels={"1": ["Fork"], "2": ["GoX"]})))
    code, _, err = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", "F Fork & G F GoX")
    assert code == 2 and err.count("\n") == 1
    assert "'ork' (Spot reads Fork as F ork: write the label in double quotes, \"Fork\")" in err
    assert "'oX' (Spot reads GoX as G oX: write the label in double quotes, \"GoX\")" in err
    code, out, _ = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", 'F "Fork"', "--json")
    assert code == 0 and json.loads(out)["pmax"] == pytest.approx(0.7)


@needs_stormpy
def test_pmax_prism(capsys, tmp_path):
    from deepqsq.models import explicit
    from deepqsq.models.prism import to_prism

    path = tmp_path / "m.prism"
    path.write_text(to_prism(explicit.from_dict(MODEL)))
    code, out, _ = run(capsys, "pmax", "--env", f"prism:{path}", "--formula", "F goal & G !unsafe", "--json")
    assert code == 0 and json.loads(out)["pmax"] == pytest.approx(0.7)


def test_automaton_outputs(capsys, tmp_path):
    code, out, _ = run(capsys, "automaton", "(FG a | FG b) & G !c")
    assert code == 0 and "Q_N" in out and "F1" in out and "violation" in out
    code, out, _ = run(capsys, "automaton", "GF a -> GF b", "--hoa", "-")
    assert code == 0 and spot.are_equivalent(spot.automaton(out), spot.formula("GF a -> GF b"))
    code, _, _ = run(capsys, "automaton", "FG a", "--dot", str(tmp_path / "a.dot"), "--json")
    assert (tmp_path / "a.dot").read_text().startswith("digraph")


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["automaton", "G (a"], "does not parse"),
        (["pmax", "--env", "deepqsq/NoSuch-v0", "--formula", "F a"], "unknown environment"),
        (
            ["pmax", "--env", "deepqsq/GridWorld-v0", "--env-kwargs", '{"layout": "S S"}', "--formula", "F a"],
            "second start",
        ),
        (["pmax", "--env-kwargs", "{oops"], "not valid JSON"),
        (["pmax", "--env-kwargs", "[1]"], "must be a JSON object"),
        (["pmax", "--env", "deepqsq/GridWorld-v0", "--env-kwargs", '{"layout": "S a"}'], "--formula is required"),
        (["pmax", "--nope"], "unrecognized arguments"),
        (["pmax", "--env", "explicit:/does/not/exist.json", "--formula", "F a"], "cannot read"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, argv, fragment):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("deepqsq: error:")
    assert fragment in err


def test_bad_model_file(capsys, tmp_path):
    doc = dict(MODEL, transitions=[[0, 0, 0, 0.4], [1, 0, 1, 1.0], [2, 0, 2, 1.0]])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(capsys, "pmax", "--env", f"explicit:{path}", "--formula", "F goal")
    assert code == 2 and "sum to 0.4" in err and err.count("\n") == 1


def test_console_script_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "deepqsq", "pmax", "--env", "nope"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
