"""Quantum action selection (Algorithm 2): the noisy Grover circuit, its exact outcome
tables, and the selector used in QSQ-learning.

``qiskit`` and ``qiskit-aer`` are imported on first use.
"""

from deepqsq.quantum.circuit import CONVENTION, grover_circuit, grover_iterations, n_qubits, readout_confusion
from deepqsq.quantum.distribution import CircuitSampler, action_distribution, action_table, outcome_table

__all__ = [
    "CONVENTION",
    "CircuitSampler",
    "action_distribution",
    "action_table",
    "grover_circuit",
    "grover_iterations",
    "n_qubits",
    "outcome_table",
    "readout_confusion",
]
