"""The Explorer contract: value-based selectors report the probability they drew with."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from deepqsq.explore import Schedule, make_selector
from deepqsq.explore.explorer import CategoricalExplorer, Explorer, SelectorExplorer, selection_probabilities


@pytest.mark.parametrize(("kind", "param"), [("egreedy", 0.3), ("boltzmann", 0.5), ("greedy", 0.0), ("quantum", 0.1)])
def test_selector_explorer_draws_with_the_probabilities_it_reports(kind, param):
    """Chi-square of 40,000 draws against selection_probabilities, on rows with ties
    and unavailable actions; the reported probability is that of the drawn action."""
    selector = make_selector(kind, Schedule("constant", param, param, 1))
    ex = SelectorExplorer(selector, selector.parameter(1), 4)
    assert isinstance(ex, Explorer) and ex.takes == "values"
    scores = np.array([[0.2, 0.9, 0.9, 0.1], [0.5, -1.0, 0.3, 0.0]])
    mask = np.array([[True, True, True, False], [True, True, True, True]])
    n = 20_000
    x = np.repeat(scores, n, axis=0)
    m = np.repeat(mask, n, axis=0)
    u = np.random.default_rng(0).random((2 * n, ex.n_uniforms))
    choice = ex.choose(x, m, u)
    p = selection_probabilities(selector.kind, ex.parameter, scores, mask, ex.table)
    assert np.allclose(p.sum(axis=1), 1.0) and (p[~mask] == 0).all()
    assert np.allclose(choice.prob, p[np.repeat([0, 1], n), choice.actions])
    for row in range(2):
        counts = np.bincount(choice.actions[row * n : (row + 1) * n], minlength=4)
        support = p[row] > 0
        assert counts[~support].sum() == 0
        if support.sum() > 1:
            assert stats.chisquare(counts[support], n * p[row, support]).pvalue > 1e-4


def test_categorical_explorer_restricts_to_the_available_actions():
    ex = CategoricalExplorer()
    probs = np.array([[0.5, 0.25, 0.25]])
    choice = ex.choose(np.repeat(probs, 3, 0), np.array([[True, False, True]] * 3), np.array([[0.1], [0.6], [0.99]]))
    assert choice.actions.tolist() == [0, 0, 2]
    assert np.allclose(choice.prob, [2 / 3, 2 / 3, 1 / 3])
