"""Small graph algorithms on edge arrays (scipy's csgraph underneath).

Graphs are given as ``n`` nodes and two int arrays ``src``, ``dst`` of equal length.
Used by the automaton construction (sinks, accepting cycles) and the exact evaluator
(end components, bottom SCCs, reachability).
"""

from __future__ import annotations

import numpy as np


def _matrix(n: int, src: np.ndarray, dst: np.ndarray):
    import scipy.sparse as sp

    data = np.ones(len(src), dtype=np.int8)
    return sp.csr_matrix((data, (np.asarray(src), np.asarray(dst))), shape=(n, n))


def strongly_connected(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[int, np.ndarray]:
    """Strongly connected components.

    Returns:
        ``(count, labels)`` with ``labels`` an int array of length ``n``.

    """
    from scipy.sparse.csgraph import connected_components

    if n == 0:
        return 0, np.zeros(0, dtype=np.int64)
    count, labels = connected_components(_matrix(n, src, dst), directed=True, connection="strong")
    return int(count), labels.astype(np.int64)


def nontrivial_components(n: int, src: np.ndarray, dst: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """bool per component label: the component holds at least one edge (a cycle)."""
    src, dst = np.asarray(src), np.asarray(dst)
    count = int(labels.max()) + 1 if n else 0
    out = np.zeros(count, dtype=bool)
    inner = labels[src] == labels[dst]
    out[labels[src[inner]]] = True
    return out


def backward_reachable(n: int, src: np.ndarray, dst: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """bool ``(n,)``: nodes from which some node in ``targets`` (bool mask) is reachable."""
    from scipy.sparse.csgraph import breadth_first_order

    targets = np.asarray(targets, dtype=bool)
    if not targets.any():
        return np.zeros(n, dtype=bool)
    # Reverse graph plus a virtual root pointing at every target.
    root = n
    rsrc = np.concatenate([np.asarray(dst), np.full(int(targets.sum()), root)])
    rdst = np.concatenate([np.asarray(src), np.flatnonzero(targets)])
    order = breadth_first_order(_matrix(n + 1, rsrc, rdst), root, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n]


def forward_reachable(n: int, src: np.ndarray, dst: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """bool ``(n,)``: nodes reachable from some node in ``sources`` (bool mask)."""
    return backward_reachable(n, dst, src, sources)
