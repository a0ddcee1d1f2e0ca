"""The Python API: deepqsq.train, its result, callbacks."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepqsq.cli import main


def test_readme_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the README runs as written (from the repository root)."""
    import re

    root = Path(__file__).resolve().parents[1]
    blocks = re.findall(r"```python\n(.*?)```", (root / "README.md").read_text(), flags=re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(root)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})


def test_train_matches_the_command_line(tmp_path):
    import deepqsq

    over = ["train.runs=2", "train.episodes=30", "train.steps_per_episode=50", "train.plots=false"]
    result = deepqsq.train(None, tmp_path / "api", overrides=over)
    assert main(["train", "--out", str(tmp_path / "cli"), "--quiet", *sum((["--set", o] for o in over), [])]) == 0
    cli = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert result.summary["unsafe_visits"] == cli["unsafe_visits"]
    assert result.summary["policy_satisfaction"] == cli["policy_satisfaction"]
    assert result.metrics["unsafe_visits"].shape == (2, 30)
    assert result.metrics["unsafe_visits"].sum(axis=1).tolist() == cli["unsafe_visits"]
    from deepqsq import policy_satisfaction

    sats = [policy_satisfaction(result.product, p).probability for p in result.policy()]
    assert sats == pytest.approx(cli["policy_satisfaction"], abs=1e-9)
    # A Config object and a mapping give the same run.
    again = deepqsq.train(result.config, tmp_path / "again")
    assert again.summary["unsafe_visits"] == cli["unsafe_visits"]
