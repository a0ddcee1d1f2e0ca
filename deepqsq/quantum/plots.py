"""Figures of the quantum selector, after the paper's Figs. 4 and 5.

* :func:`noise_levels` (Fig. 5): the outcome probabilities of the marked state and of
  the others at three noise levels, for 2 and 3 qubits, and ``P(marked)`` against
  the noise level.
* :func:`backends` (Fig. 4): the measured distribution of the 2-qubit circuit marking
  ``|00>`` with 1,024 shots on the noise-free simulator, the noisy simulator and,
  when qiskit-ibm-runtime is installed, the fake Belem backend (the model of the
  5-qubit machine the paper used).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepqsq.figures import pyplot as _plt
from deepqsq.figures import save_png as _save
from deepqsq.quantum.distribution import CircuitSampler, outcome_table


def _labels(n: int) -> list[str]:
    # qiskit order: qubit 0 rightmost.
    return [format(k, f"0{n}b") for k in range(2**n)]


def noise_levels(path: str | Path, levels=(0.1, 0.05, 0.01), qubits=(2, 3)) -> None:
    """Fig. 5 analogue (``p_gate = p_meas = p``, marked state ``|0...0>``)."""
    plt = _plt()
    fig, axes = plt.subplots(2, len(qubits), figsize=(5.2 * len(qubits), 6.4), squeeze=False)
    grid = np.linspace(0.0, 0.2, 21)
    for j, n in enumerate(qubits):
        ax = axes[0, j]
        width = 0.8 / len(levels)
        x = np.arange(2**n)
        for i, p in enumerate(levels):
            ax.bar(x + (i - (len(levels) - 1) / 2) * width, outcome_table(n, p, p)[0], width, label=f"p = {p}")
        ax.set_xticks(x, _labels(n), rotation=90 if n > 2 else 0)
        ax.set_title(f"{n} qubits, marked |{'0' * n}>: outcome probabilities", fontsize=9)
        ax.set_ylabel("probability")
        ax.legend(fontsize=8)
        ax = axes[1, j]
        marked = [outcome_table(n, p, p)[0, 0] for p in grid]
        other = [outcome_table(n, p, p)[0, 1:].max() for p in grid]
        ax.plot(grid, marked, "o-", ms=3, label="marked")
        ax.plot(grid, other, "s-", ms=3, label="most likely other")
        ax.axhline(1 / 2**n, color="grey", lw=0.8, ls="--", label="uniform")
        ax.set_xlabel("p_gate = p_meas")
        ax.set_ylabel("probability")
        ax.set_title(f"{n} qubits: P(outcome) against the noise level", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, Path(path))


def backends(path: str | Path, shots: int = 1024, p_noisy: float = 0.1, seed: int = 0) -> list[str]:
    """Fig. 4 analogue; returns the backends drawn."""
    plt = _plt()
    runs = [
        ("noise-free simulator", CircuitSampler(0.0, 0.0)),
        (f"noisy simulator (p = {p_noisy})", CircuitSampler(p_noisy, p_noisy)),
    ]
    try:
        runs.append(("fake Belem backend", CircuitSampler(backend="fake_belem")))
    except ValueError:
        pass
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    x = np.arange(4)
    width = 0.8 / len(runs)
    for i, (name, sampler) in enumerate(runs):
        freq = sampler.counts(4, 0, shots, seed) / shots
        ax.bar(x + (i - (len(runs) - 1) / 2) * width, freq, width, label=name)
    ax.set_xticks(x, _labels(2))
    ax.set_ylabel(f"frequency ({shots} shots)")
    ax.set_title("2 qubits, one Grover iteration marking |00>", fontsize=9)
    ax.legend(fontsize=8)
    _save(fig, Path(path))
    return [name for name, _ in runs]
