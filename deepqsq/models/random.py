"""Random explicit MDPs, for tests and checks that must hold on every model."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from deepqsq.models.mdp import ExplicitMDP


def random_mdp(
    rng: np.random.Generator, n: int, aps: Sequence[str], n_actions: int = 2, label_p: float = 0.4
) -> ExplicitMDP:
    """A random MDP: ``n`` states starting in 0, every action available everywhere
    with 1-3 successors drawn without replacement and Dirichlet(1) probabilities, each
    proposition of ``aps`` labelling each state with probability ``label_p``.
    """
    rows = []
    for s in range(n):
        for a in range(n_actions):
            k = int(rng.integers(1, 4))
            dst = rng.choice(n, size=min(k, n), replace=False)
            p = rng.dirichlet(np.ones(len(dst)))
            rows += [(s, a, int(d), float(q)) for d, q in zip(dst, p, strict=True)]
    labels = [[ap for ap in aps if rng.random() < label_p] for _ in range(n)]
    return ExplicitMDP.from_transitions([f"a{i}" for i in range(n_actions)], rows, labels, 0, n_states=n)
