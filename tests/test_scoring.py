"""Eq. 25 and the greedy tie rule, against their definitions and the agent's own choice."""

from __future__ import annotations

import numpy as np
import pytest

from deepqsq.explore.selectors import argmax_random
from deepqsq.learners.scoring import eq25_scores, greedy_distribution


def test_eq25_scores_follow_the_equation():
    rng = np.random.default_rng(0)
    n, a, eps = 50, 4, 2
    q, qs, us = rng.random((n, a + eps)), rng.random((n, a)), rng.random(n)
    beta = 3.5
    got = eq25_scores(q, qs, us, beta)
    for i in range(n):
        for k in range(a + eps):
            safety = qs[i, k] if k < a else us[i]  # an ε-action keeps the state
            assert got[i, k] == q[i, k] + beta * safety
    with pytest.raises(ValueError, match="shapes"):
        eq25_scores(q, qs[:, :3].T, us, beta)


def test_greedy_distribution_is_the_agents_greedy_choice():
    """For every row, the agent's tie-broken argmax over a fine grid of uniforms picks
    each action as often as the distribution says (exact ties only)."""
    rng = np.random.default_rng(1)
    scores = rng.integers(0, 3, size=(200, 6)).astype(float)
    scores[0, :] = [1.0, 1.0 + 1e-15, 0, 0, 0, 0]  # a near-tie is not a tie
    mask = rng.random((200, 6)) < 0.7
    mask[1] = False
    dist = greedy_distribution(scores, mask)
    grid = (np.arange(6000) + 0.5) / 6000
    for i in range(len(scores)):
        if not mask[i].any():
            assert (dist[i] == 0).all()
            continue
        picks = np.bincount([argmax_random(scores[i], mask[i], u) for u in grid], minlength=6) / len(grid)
        assert picks == pytest.approx(dist[i], abs=1e-9)
    assert dist[0, 1] == 1.0 or not mask[0, 1]
