"""Explicit-MDP JSON files, format ``deepqsq.explicit-mdp/1``.

A file is one JSON object::

    {
      "format": "deepqsq.explicit-mdp/1",
      "actions": ["left", "right"],
      "initial_state": 0,
      "labels": {"1": ["goal"], "2": ["unsafe"]},
      "transitions": [[0, 0, 0, 1.0], [0, 1, 1, 0.9], [0, 1, 2, 0.1], ...]
    }

* ``actions``: action names; an action index refers to this list.
* ``initial_state``: the start state's index.
* ``labels``: maps a state index, written as a string, to the propositions that hold
  there; states not listed have none.
* ``transitions``: ``[state, action index, next state, probability]``. An action is
  available in a state iff it has transitions there, each state needs one, and per
  (state, action) the probabilities sum to 1 within 1e-9.
* ``state_names`` (optional): a readable name per state.
* ``propositions`` (optional): propositions the model declares besides those in
  ``labels``, e.g. a label that holds in no state. The model declares every proposition
  of ``labels`` and of this list (``ExplicitMDP.declared``); a formula over any other
  name is refused as a typo.

States are numbered ``0..n-1`` with ``n`` one more than the largest index used.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from deepqsq.errors import ModelError
from deepqsq.models.mdp import ExplicitMDP

FORMAT = "deepqsq.explicit-mdp/1"
_REQUIRED = ("format", "actions", "initial_state", "labels", "transitions")
_OPTIONAL = ("state_names", "propositions")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def from_dict(data: Any, source: str = "model") -> ExplicitMDP:
    """Validate a parsed explicit-MDP document and build the model.

    Raises:
        ModelError: Naming the first problem (missing or unknown key, wrong type,
            bad index or probability), prefixed with ``source``.

    """
    try:
        return _from_dict(data)
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None


def _from_dict(data: Any) -> ExplicitMDP:
    if not isinstance(data, dict):
        raise ModelError("expected a JSON object")
    for key in _REQUIRED:
        if key not in data:
            raise ModelError(f"missing key {key!r}")
    unknown = sorted(set(data) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise ModelError(f"unknown key {unknown[0]!r}")
    if data["format"] != FORMAT:
        raise ModelError(f"format is {data['format']!r}, expected {FORMAT!r}")
    actions = data["actions"]
    if not isinstance(actions, list) or not actions or not all(isinstance(a, str) for a in actions):
        raise ModelError("actions must be a non-empty list of names")
    if len(set(actions)) != len(actions):
        raise ModelError("actions: names must be unique")
    init = data["initial_state"]
    if not _is_int(init):
        raise ModelError(f"initial_state must be an integer, got {init!r}")
    labels_in = data["labels"]
    if not isinstance(labels_in, dict):
        raise ModelError("labels must be an object mapping state indices to lists of propositions")
    labels: dict[int, list[str]] = {}
    for k, v in labels_in.items():
        if not (k.isascii() and k.isdigit()):
            raise ModelError(f"labels: key {k!r} is not a state index")
        if not isinstance(v, list):
            raise ModelError(f"labels[{k!r}] must be a list of propositions")
        labels[int(k)] = v
    transitions = data["transitions"]
    if not isinstance(transitions, list) or not transitions:
        raise ModelError("transitions must be a non-empty list")
    for i, t in enumerate(transitions):
        if not (isinstance(t, list) and len(t) == 4):
            raise ModelError(f"transitions[{i}] must be [state, action, next_state, probability]")
        s, a, d, p = t
        if not (_is_int(s) and _is_int(a) and _is_int(d)):
            raise ModelError(f"transitions[{i}]: state, action and next state must be integers")
        if isinstance(p, bool) or not isinstance(p, (int, float)):
            raise ModelError(f"transitions[{i}]: probability must be a number")
    names = data.get("state_names")
    if names is not None and not (isinstance(names, list) and all(isinstance(x, str) for x in names)):
        raise ModelError("state_names must be a list of strings")
    extra = data.get("propositions", [])
    if not (isinstance(extra, list) and all(isinstance(p, str) and p for p in extra)):
        raise ModelError("propositions must be a list of non-empty names")
    if len(set(extra)) != len(extra):
        raise ModelError("propositions: names must be unique")
    declared = set(extra) | {p for v in labels.values() for p in v if isinstance(p, str)}
    n_states = None if names is None else len(names)
    return ExplicitMDP.from_transitions(
        actions, transitions, labels, init, n_states=n_states, state_names=names, declared=declared
    )


def load(path: str | os.PathLike) -> ExplicitMDP:
    """Read an explicit-MDP JSON file.

    Raises:
        ModelError: If the file cannot be read, is not JSON, or is not a valid model.

    """
    from deepqsq.io import read_text

    p = Path(path)
    text = read_text(p, ModelError)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelError(f"{p}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    return from_dict(data, str(p))


def to_dict(model: ExplicitMDP) -> dict[str, Any]:
    """The model as an explicit-MDP document (a fixed start state is required).

    ``propositions`` lists every declared proposition when some of them label no state.
    """
    starts = model.start_states
    if len(starts) != 1:
        raise ModelError("the explicit-MDP format has one initial state; this model has a distribution")
    doc: dict[str, Any] = {
        "format": FORMAT,
        "actions": list(model.actions),
        "initial_state": int(starts[0]),
        "labels": {str(s): sorted(lab) for s, lab in enumerate(model.labels) if lab},
        "transitions": [
            [int(s), int(a), int(d), float(p)]
            for s, a, d, p in zip(model.src, model.act, model.dst, model.prob, strict=True)
        ],
    }
    if model.state_names is not None:
        doc["state_names"] = list(model.state_names)
    if model.declared is not None and model.declared != model.propositions:
        doc["propositions"] = sorted(model.declared)
    return doc


def save(model: ExplicitMDP, path: str | os.PathLike) -> None:
    """Write the model atomically as explicit-MDP JSON."""
    from deepqsq.io import write_text_atomic

    write_text_atomic(path, json.dumps(to_dict(model), indent=1) + "\n")
