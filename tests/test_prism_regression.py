"""The PRISM regression suite (tests/data/prism/): every model loads with exactly Storm's
labels, and every stored answer (Storm's, and our own) is still what we compute.

The stored values come from ``python scripts/prism_regression.py --write`` (Storm in
floating point and in exact arithmetic, and deepqsq, all agreeing when written).
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import needs_stormpy

DATA = Path(__file__).parent / "data" / "prism"
MANIFEST = json.loads((DATA / "regression.json").read_text())["models"]
CASES = [(entry["model"], entry["constants"], f) for entry in MANIFEST for f in entry["formulas"]]

STORM_REL = 1e-6
"""Storm's floating-point values: its default precision, relative."""
OURS_ABS = 2e-9
"""Our values are guaranteed within 1e-9: a stored one and a fresh one within twice that."""


def _storm_model(path: Path, constants: str):
    """The model built by stormpy alone (no deepqsq code), with every label."""
    import stormpy

    program = stormpy.parse_prism_program(str(path))
    if constants:
        program, _ = stormpy.instantiate_constants(program, constants)
    options = stormpy.BuilderOptions()
    options.set_build_all_labels()
    return stormpy.build_model(program, options=options)


_loaded: dict[tuple[str, str], object] = {}


def _load(name: str, constants: str):
    from deepqsq.models import prism

    key = (name, constants)
    if key not in _loaded:
        _loaded[key] = prism.load(DATA / name, constants=constants)
    return _loaded[key]


def test_the_suite_covers_what_it_should():
    """Every model file is in the manifest; the manifest holds labels of every shape."""
    files = sorted(p.name for p in DATA.glob("*.prism"))
    assert files == sorted({entry["model"] for entry in MANIFEST}) and len(files) >= 10
    text = " ".join(f["formula"] for _, _, f in CASES)
    for shape in ("Rzero", "Rone", "Crit_2", "_half", "T1", "Busy__0", "p0x41", "Tok0", "END", '"Fork"', '"Full"'):
        assert shape in text, shape
    assert '"formula": "(G F Rzero) & (G F Rone)"' in (DATA / "regression.json").read_text()


@needs_stormpy
@pytest.mark.parametrize("name, constants", sorted({(m, c) for m, c, _ in CASES}))
def test_labels_equal_storms_state_by_state(name, constants):
    built = _storm_model(DATA / name, constants)
    model = _load(name, constants)
    assert model.n_states == built.nr_states
    storm_labels = set(built.labeling.get_labels()) - {"init", "deadlock"}
    assert model.declared == storm_labels
    for label in sorted(storm_labels):
        ours = [s for s in range(model.n_states) if label in model.labels[s]]
        assert ours == list(built.labeling.get_states(label)), label
    assert list(np.flatnonzero(model.initial)) == sorted(built.initial_states)


@needs_stormpy
@pytest.mark.parametrize("name, constants, case", CASES, ids=[f"{m}:{f['formula']}" for m, _, f in CASES])
def test_pmax_equals_the_stored_values(name, constants, case):
    from deepqsq.exact import pmax

    result = pmax(_load(name, constants), case["formula"], warn=False)
    exact = float(Fraction(case["storm_exact"]))
    assert result.pmax == pytest.approx(case["storm"], rel=STORM_REL, abs=1e-12)
    assert result.pmax == pytest.approx(exact, rel=0, abs=OURS_ABS)
    assert result.pmax == pytest.approx(case["ours"], rel=0, abs=OURS_ABS)
