"""Outcome distributions of the noisy Grover circuit: exact tables and real shots.

One noisy single-shot selection is one draw from a fixed table
``P(outcome | n, marked, p_gate, p_meas)`` (docs/paper.md, quantum). Two methods give it:

* ``exact``: Aer's density-matrix simulation of the decomposed circuit with the gate
  noise, then the readout confusion matrix (``save_probabilities`` ignores readout
  errors, so it is applied here). Tables are cached in memory and on disk
  (``$DEEPQSQ_CACHE_DIR`` or ``~/.cache/deepqsq``), keyed by the conventions' version.
* ``circuit``: the circuit run with shots on ``AerSimulator`` with the noise model,
  seeded; or on any qiskit backend, e.g. ``backend="fake_belem"``
  (``AerSimulator.from_backend(FakeBelemV2())``, the model of the 5-qubit machine of
  the paper's Fig. 4; needs the ``ibm`` extra, qiskit-ibm-runtime), whose own noise
  then replaces ``p_gate`` and ``p_meas``.

**Rejection.** With ``M`` actions and ``2**n > M`` basis states, an outcome ``>= M``
names no action: it is rejected and the circuit is measured again, so the action
distribution is the outcome distribution restricted to ``0..M-1`` and renormalised.
Mapping such outcomes to the greedy action or taking them modulo ``M`` would move
probability to particular actions and distort exploration (docs/paper.md, quantum).
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from deepqsq.quantum.circuit import (
    CONVENTION,
    counts_to_outcomes,
    decomposed,
    grover_circuit,
    n_qubits,
    readout_confusion,
)

METHODS = ("exact", "circuit")
BACKENDS = ("aer", "fake_belem")


def check_probability(name: str, p: float) -> float:
    """``p`` as a float in ``[0, 1]``, else a ``ValueError`` naming ``name``."""
    if isinstance(p, bool) or not isinstance(p, (int, float, np.floating)) or not 0.0 <= float(p) <= 1.0:
        raise ValueError(f"{name} = {p!r} must be a probability in [0, 1]")
    return float(p)


def _cache_path() -> Path:
    root = os.environ.get("DEEPQSQ_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "deepqsq")
    return Path(root) / f"quantum-tables-{CONVENTION.replace('/', '-')}.json"


class _TableCache:
    """Exact gate-noise outcome rows, in memory and on disk."""

    def __init__(self) -> None:
        self.rows: dict[str, list[float]] = {}
        self.loaded = False

    @staticmethod
    def key(n: int, marked: int, p_gate: float) -> str:
        return f"{n}:{marked}:{p_gate:.12g}"

    def load(self) -> None:
        if self.loaded:
            return
        self.loaded = True
        try:
            self.rows.update(json.loads(_cache_path().read_text()))
        except (OSError, ValueError):
            pass

    def save(self) -> None:
        from deepqsq.io import write_text_atomic

        path = _cache_path()
        try:
            merged = json.loads(path.read_text()) if path.exists() else {}
        except (OSError, ValueError):
            merged = {}
        merged.update(self.rows)
        try:
            write_text_atomic(path, json.dumps(merged))
        except OSError:  # a read-only home: keep the in-memory cache only
            pass


_CACHE = _TableCache()


def gate_noise_table(n: int, p_gate: float) -> np.ndarray:
    """float ``(2**n, 2**n)``: row ``marked``, the outcome distribution of the circuit
    with depolarizing gate noise only (exact, density matrix).
    """
    p_gate = check_probability("p_gate", p_gate)
    _CACHE.load()
    size = 2**n
    missing = [m for m in range(size) if _CACHE.key(n, m, p_gate) not in _CACHE.rows]
    if missing:
        from qiskit_aer import AerSimulator

        from deepqsq.quantum.circuit import noise_model

        circuits = []
        for m in missing:
            c = decomposed(n, m, measure=False).copy()
            c.save_probabilities(list(range(n)))
            circuits.append(c)
        sim = AerSimulator(method="density_matrix", noise_model=noise_model(p_gate, 0.0))
        result = sim.run(circuits).result()
        for i, m in enumerate(missing):
            probs = np.clip(np.asarray(result.data(i)["probabilities"], dtype=float), 0.0, None)
            _CACHE.rows[_CACHE.key(n, m, p_gate)] = (probs / probs.sum()).tolist()
        _CACHE.save()
    return np.array([_CACHE.rows[_CACHE.key(n, m, p_gate)] for m in range(size)])


def outcome_table(n: int, p_gate: float, p_meas: float) -> np.ndarray:
    """float ``(2**n, 2**n)``: ``P(outcome | marked)`` with gate and readout noise (exact)."""
    p_meas = check_probability("p_meas", p_meas)
    if n == 0:
        return np.ones((1, 1))
    return gate_noise_table(n, p_gate) @ readout_confusion(n, p_meas)


def reject(table: np.ndarray, n_actions: int) -> np.ndarray:
    """Rows ``0..M-1`` restricted to outcomes ``0..M-1`` and renormalised (rejection)."""
    sub = table[:n_actions, :n_actions]
    return sub / sub.sum(axis=1, keepdims=True)


@lru_cache(maxsize=4096)
def _action_table(n_actions: int, p_gate: float, p_meas: float) -> np.ndarray:
    table = reject(outcome_table(n_qubits(n_actions), p_gate, p_meas), n_actions)
    table.setflags(write=False)
    return table


def action_table(n_actions: int, p_gate: float, p_meas: float) -> np.ndarray:
    """float ``(M, M)``: ``P(action | marked action)`` for ``M`` available actions (exact)."""
    if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)) or n_actions < 1:
        raise ValueError(f"n_actions = {n_actions!r} must be an integer of at least 1")
    return _action_table(int(n_actions), check_probability("p_gate", p_gate), check_probability("p_meas", p_meas))


def resolve_backend(backend: Any, p_gate: float, p_meas: float) -> Any:
    """An Aer simulator: ours with the paper's noise (``None`` / ``"aer"``), the fake
    Belem device (``"fake_belem"``), or a backend object as given.
    """
    from qiskit_aer import AerSimulator

    if backend is None or backend == "aer":
        from deepqsq.quantum.circuit import noise_model

        return AerSimulator(noise_model=noise_model(p_gate, p_meas))
    if backend == "fake_belem":
        try:
            from qiskit_ibm_runtime.fake_provider import FakeBelemV2
        except ImportError:
            raise ValueError("backend = 'fake_belem' needs qiskit-ibm-runtime: pip install 'deepqsq[ibm]'") from None
        return AerSimulator.from_backend(FakeBelemV2())
    if isinstance(backend, str):
        raise ValueError(
            f"backend = {backend!r} is unknown; choose one of {', '.join(BACKENDS)} or pass a qiskit backend"
        )
    return backend


class CircuitSampler:
    """Single-shot selections on a backend, each seeded from a caller's stream.

    Args:
        p_gate, p_meas: The noise of the default Aer backend (ignored by others).
        backend: ``None`` / ``"aer"``, ``"fake_belem"`` or a qiskit backend.

    """

    def __init__(self, p_gate: float = 0.0, p_meas: float = 0.0, backend: Any = None) -> None:
        self.p_gate = check_probability("p_gate", p_gate)
        self.p_meas = check_probability("p_meas", p_meas)
        self.default = backend is None or backend == "aer"
        self.backend = resolve_backend(backend, self.p_gate, self.p_meas)
        self._circuits: dict[tuple[int, int], Any] = {}

    def circuit(self, n: int, marked: int) -> Any:
        """The circuit to run for ``(n, marked)`` (decomposed, or transpiled for the backend)."""
        key = (n, marked)
        c = self._circuits.get(key)
        if c is None:
            from qiskit import transpile

            c = (
                decomposed(n, marked)
                if self.default
                else transpile(grover_circuit(n, marked), self.backend, optimization_level=0)
            )
            self._circuits[key] = c
        return c

    def counts(self, n_actions: int, marked: int, shots: int, seed: int) -> np.ndarray:
        """int ``(2**n,)``: outcome counts of ``shots`` shots (before rejection)."""
        n = n_qubits(n_actions)
        if n == 0:
            return np.array([shots])
        result = self.backend.run(self.circuit(n, marked), shots=int(shots), seed_simulator=int(seed)).result()
        return counts_to_outcomes(result.get_counts(), n)

    def select(self, n_actions: int, marked: int, rng: np.random.Generator) -> int:
        """One selection: single shots until the outcome names an action (rejection)."""
        while True:
            outcomes = self.counts(n_actions, marked, 1, int(rng.integers(0, 2**31 - 1)))
            k = int(np.flatnonzero(outcomes)[0])
            if k < n_actions:
                return k


def action_distribution(
    n_actions: int,
    marked: int,
    p_gate: float,
    p_meas: float,
    method: str = "exact",
    shots: int | None = None,
    backend: Any = None,
    seed: int = 0,
) -> np.ndarray:
    """The probability of each of ``n_actions`` actions when ``marked`` is the best one.

    Args:
        n_actions: ``M >= 1`` available actions.
        marked: The marked (best) action, ``0 <= marked < M``.
        p_gate: Depolarizing probability on h, x and cx gates.
        p_meas: Readout flip probability.
        method: ``"exact"`` (density matrix and confusion matrix) or ``"circuit"``
            (``shots`` seeded shots; the empirical frequencies of the accepted outcomes).
        shots: Shots for ``method="circuit"`` (default 8192).
        backend: For ``method="circuit"``: ``None`` / ``"aer"``, ``"fake_belem"`` or a
            qiskit backend.
        seed: Simulator seed for ``method="circuit"``.

    Returns:
        float ``(n_actions,)`` summing to 1.

    Raises:
        ValueError: Naming the argument: ``n_actions < 1``, ``marked`` out of range,
            a probability outside ``[0, 1]``, an unknown method or backend.

    """
    if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)) or n_actions < 1:
        raise ValueError(f"n_actions = {n_actions!r} must be an integer of at least 1")
    if isinstance(marked, bool) or not isinstance(marked, (int, np.integer)) or not 0 <= marked < n_actions:
        raise ValueError(f"marked = {marked!r} must be an action index in [0, {n_actions - 1}]")
    p_gate = check_probability("p_gate", p_gate)
    p_meas = check_probability("p_meas", p_meas)
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is unknown; choose one of {', '.join(METHODS)}")
    if method == "exact":
        if backend not in (None, "aer"):
            raise ValueError("backend applies to method='circuit' only (exact tables use the paper's noise model)")
        return action_table(int(n_actions), p_gate, p_meas)[int(marked)].copy()
    shots = 8192 if shots is None else shots
    if isinstance(shots, bool) or not isinstance(shots, (int, np.integer)) or shots < 1:
        raise ValueError(f"shots = {shots!r} must be a positive integer")
    counts = CircuitSampler(p_gate, p_meas, backend).counts(int(n_actions), int(marked), int(shots), int(seed))
    accepted = counts[:n_actions].astype(float)
    if accepted.sum() == 0:
        raise ValueError("no shot named an action; increase shots")
    return accepted / accepted.sum()
