"""The Grover action-selection circuit of Algorithm 2, with its pinned conventions.

Conventions (they change the outcome distribution, so they are fixed here and the
tests hold golden tables for them):

* **Register.** ``M`` available actions use ``n`` qubits with ``M <= 2**n < 2M``
  (Eq. 30 as Algorithm 2 states it), plus one ancilla. ``M = 1`` needs no circuit.
* **Action <-> basis state.** The ``k``-th available action (in increasing product
  action order) is the basis state ``|k>`` read little-endian as qiskit does: qubit
  ``j`` holds bit ``j`` of ``k``. The paper's ``|q1 q2>`` labels list bit 0 first, so
  up ``|00>``, down ``|10>``, left ``|01>``, right ``|11>`` are actions 0, 1, 2, 3.
* **Oracle** (Eq. 27): the ancilla is prepared in ``|->`` (X, H); X gates on the
  qubits where the marked state has a 0, a multi-controlled X onto the ancilla, the
  same X gates again: the marked state's sign flips.
* **Diffusion** (``U_s = 2|psi><psi| - I`` up to a global phase): H and X on every
  qubit, the multi-controlled X onto the ancilla, X and H again.
* **Iterations**: the loop of Algorithm 2, ``while iteration < pi/(4 theta) - 1/2``
  with ``sin theta = 1/sqrt(2**n)``, i.e. the bound rounded up. The bound is computed
  with a tolerance: for ``n = 2`` it is exactly 1 but evaluates to
  0.9999999999999998 in floating point (docs/paper.md, quantum).
* **Decomposition**: transpiled at ``optimization_level=0`` into
  ``h, x, cx, t, tdg, p, rz`` (the multi-controlled X without extra ancillas).
  Higher optimization levels merge gates and change the noise (docs/paper.md, quantum).
* **Noise** (the paper's qiskit noise model): depolarizing error ``p_gate`` after
  every ``h`` and ``x`` (one-qubit) and every ``cx`` (two-qubit); the phase gates
  ``t, tdg, p, rz`` are noiseless; each measured bit is flipped with probability
  ``p_meas`` (readout error).
* **Measurement**: the ``n`` action qubits, one shot.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

BASIS_GATES = ("h", "x", "cx", "t", "tdg", "p", "rz")
NOISY_1Q = ("h", "x")
NOISY_2Q = ("cx",)
CONVENTION = "deepqsq-grover/1"
"""Version tag of the conventions above (part of cache keys and golden tables)."""


def n_qubits(n_actions: int) -> int:
    """``n`` with ``M <= 2**n < 2M`` (0 for a single action)."""
    if n_actions < 1:
        raise ValueError(f"n_actions = {n_actions} must be at least 1")
    return int(n_actions - 1).bit_length()


def grover_iterations(n: int) -> int:
    """Iterations of Algorithm 2's loop for ``n`` qubits (0 for ``n = 0``)."""
    if n == 0:
        return 0
    theta = math.asin(1.0 / math.sqrt(2**n))
    bound = math.pi / (4.0 * theta) - 0.5
    return max(1, math.ceil(bound - 1e-9))


def grover_circuit(n: int, marked: int, measure: bool = True) -> Any:
    """The logical circuit (before decomposition) marking basis state ``marked``."""
    from qiskit import QuantumCircuit

    if not 0 <= marked < 2**n:
        raise ValueError(f"marked = {marked} is outside [0, {2**n - 1}]")
    qc = QuantumCircuit(n + 1, n if measure else 0, name=f"grover_n{n}_m{marked}")
    anc = n
    qubits = list(range(n))
    qc.x(anc)
    qc.h(anc)
    for q in qubits:
        qc.h(q)
    zeros = [q for q in qubits if not (marked >> q) & 1]
    for _ in range(grover_iterations(n)):
        for q in zeros:  # oracle U_d (Eq. 27)
            qc.x(q)
        qc.mcx(qubits, anc)
        for q in zeros:
            qc.x(q)
        for q in qubits:  # diffusion U_s
            qc.h(q)
        for q in qubits:
            qc.x(q)
        qc.mcx(qubits, anc)
        for q in qubits:
            qc.x(q)
        for q in qubits:
            qc.h(q)
    if measure:
        qc.measure(qubits, qubits)
    return qc


@cache
def decomposed(n: int, marked: int, measure: bool = True) -> Any:
    """The circuit in the pinned gate basis at ``optimization_level=0``."""
    from qiskit import transpile

    return transpile(grover_circuit(n, marked, measure), basis_gates=list(BASIS_GATES), optimization_level=0)


def noise_model(p_gate: float, p_meas: float) -> Any:
    """The paper's noise: depolarizing ``p_gate`` on h, x, cx; readout flips ``p_meas``."""
    from qiskit_aer.noise import NoiseModel, ReadoutError, depolarizing_error

    model = NoiseModel(basis_gates=list(BASIS_GATES))
    if p_gate > 0:
        model.add_all_qubit_quantum_error(depolarizing_error(p_gate, 1), list(NOISY_1Q))
        model.add_all_qubit_quantum_error(depolarizing_error(p_gate, 2), list(NOISY_2Q))
    if p_meas > 0:
        model.add_all_qubit_readout_error(ReadoutError([[1 - p_meas, p_meas], [p_meas, 1 - p_meas]]))
    return model


def readout_confusion(n: int, p_meas: float) -> np.ndarray:
    """``C[x, y] = P(read y | state x)`` for independent bit flips with ``p_meas``:
    ``p^h (1 - p)^(n - h)``, ``h`` the Hamming distance.
    """
    states = np.arange(2**n)
    h = np.array([[bin(x ^ y).count("1") for y in states] for x in states])
    return p_meas**h * (1.0 - p_meas) ** (n - h)


def counts_to_outcomes(counts: dict[str, int], n: int) -> np.ndarray:
    """qiskit counts (bit strings, qubit 0 rightmost) to an int array per outcome."""
    out = np.zeros(2**n, dtype=np.int64)
    for bits, c in counts.items():
        out[int(bits.replace(" ", ""), 2)] += c
    return out
