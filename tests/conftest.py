from __future__ import annotations

import importlib.util
import warnings

import pytest

from deepqsq.models.random import random_mdp  # noqa: F401  (imported by the tests from here)

EXPLICIT_DOC = {
    "format": "deepqsq.explicit-mdp/1",
    "actions": ["stay", "go"],
    "initial_state": 0,
    "labels": {"1": ["goal"], "2": ["unsafe"]},
    "transitions": [[0, 0, 0, 1.0], [0, 1, 1, 0.7], [0, 1, 2, 0.3], [1, 0, 1, 1.0], [2, 0, 2, 1.0]],
}
"""A three-state explicit MDP: 'go' reaches goal w.p. 0.7 and unsafe w.p. 0.3."""

HAS_STORMPY = importlib.util.find_spec("stormpy") is not None
needs_stormpy = pytest.mark.skipif(not HAS_STORMPY, reason="stormpy (extra 'prism') is not installed")


@pytest.fixture(autouse=True)
def _quiet_pmax_zero():
    from deepqsq.exact.evaluate import PmaxZeroWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PmaxZeroWarning)
        yield


HAS_IBM = importlib.util.find_spec("qiskit_ibm_runtime") is not None
needs_ibm = pytest.mark.skipif(not HAS_IBM, reason="qiskit-ibm-runtime (extra 'ibm') is not installed")


@pytest.fixture(autouse=True, scope="session")
def _quantum_cache(tmp_path_factory):
    """Exact quantum tables are cached on disk; keep the suite's cache to itself."""
    import os

    old = os.environ.get("DEEPQSQ_CACHE_DIR")
    os.environ["DEEPQSQ_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("DEEPQSQ_CACHE_DIR", None)
    else:
        os.environ["DEEPQSQ_CACHE_DIR"] = old


def interrupt_then_checkpoint(monkeypatch, config, out, calls: int, chunk: int) -> dict:
    """Train ``config`` into ``out`` and stop it as Ctrl-C does after ``calls`` calls
    into the runner of ``chunk`` steps each (the trainer's CHUNK stays ``chunk`` for the
    rest of the test, so that a resumed run cuts its steps alike); returns the checkpoint.
    """
    from deepqsq.training import trainer as trainer_mod
    from deepqsq.training.run import train
    from deepqsq.training.trainer import Interrupted, Trainer

    monkeypatch.setattr(trainer_mod, "CHUNK", chunk)
    original = trainer_mod.Trainer._loop
    seen = {"n": 0}

    def stopping_loop(self, bar):
        advance = self.runner.advance

        def counted(n):
            advance(n)
            seen["n"] += 1
            if seen["n"] == calls:
                self._stop = True

        self.runner.advance = counted
        return original(self, bar)

    monkeypatch.setattr(trainer_mod.Trainer, "_loop", stopping_loop)
    with pytest.raises(Interrupted):
        train(config, out, progress=False)
    monkeypatch.setattr(trainer_mod.Trainer, "_loop", original)
    return Trainer.read_checkpoint(out)
