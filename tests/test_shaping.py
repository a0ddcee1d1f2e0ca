"""Reward shaping (Eq. 13-15) against exact computation (deepqsq.exact.shaping).

The paper's shaping is checked on the product augmented with its frontier T_Φ: it
leaves the optimal policy's satisfaction unchanged on the paper's grids, and a small
model shows it can change it elsewhere; the Markov potential shaping is invariant by
construction and checked to be so exactly on random models.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deepqsq.envspec import exact_model, make_env
from deepqsq.exact.product import build_product
from deepqsq.exact.shaping import augment, optimal_policy, shaping_check, transition_returns
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.models.random import random_mdp
from deepqsq.product import law
from deepqsq.product.task import Task

FORMULAS = ("GF a & GF b & G !c", "GF(a & F b) & G !c", "(FG a | FG b) & G !c", "GF a & F b")


@pytest.mark.parametrize("formula", FORMULAS)
def test_the_augmented_automaton_pays_the_products_shaping(formula):
    """Along random words with random ε-moves, the ``(e, T_Φ)`` automaton's bonus plus
    Eq. 11 equals the reward the product's own law pays with shaping on."""
    shaped = Task(formula, shaping=True)
    aug = augment(shaped)
    auto, a_auto = shaped.automaton, aug.task.automaton
    rng = np.random.default_rng(0)
    for _ in range(20):
        letter = int(rng.integers(auto.next.shape[1]))
        tphi = np.zeros((1, auto.n_states), dtype=bool)
        e = int(law.start(shaped, np.array([letter]), tphi)[0])
        x = int(a_auto.next[0, letter])
        assert aug.base[x] == e
        for _ in range(40):
            eps_k = -1
            options = np.flatnonzero(auto.eps_next[e] >= 0)
            if len(options) and rng.random() < 0.2:
                eps_k = int(rng.choice(options))
            letter = int(rng.integers(auto.next.shape[1]))
            out = law.automaton_step(
                shaped, np.array([e]), np.array([letter]), np.array([eps_k < 0]), np.array([eps_k]), tphi
            )
            if eps_k >= 0:
                expected, x = 0.0, int(a_auto.eps_next[x, eps_k])
            else:
                expected = (1.0 - shaped.r_F) * bool(auto.accepting[e, letter]) + aug.bonus[x, letter]
                x = int(a_auto.next[x, letter])
            e = int(out.eldgba[0])
            assert aug.base[x] == e
            assert float(out.reward[0]) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "formula", "horizon"),
    [
        ("deepqsq/SafeAbsorbingGrid-v0", {}, "(FG a | FG b) & G !c", None),
        ("deepqsq/SafeAbsorbingGrid-v0", {"stochastic": True}, "(FG a | FG b) & G !c", None),
        ("deepqsq/SlipperyGrid-v0", {"p": 0.15}, "GF(goal1 & F goal2) & G !unsafe", 400),
    ],
)
def test_shaping_keeps_the_optimal_satisfaction_on_the_paper_grids(env_id, kwargs, formula, horizon):
    """Examples 1 (both) and 2: with either shaping the optimal policy satisfies the
    task with the probability the unshaped optimum does, which is Pmax in Example 1;
    in Example 2 (Pmax 0) its expected rounds and safety within the horizon agree."""
    check = shaping_check(exact_model(make_env(env_id, kwargs)), Task(formula), horizon=horizon)
    assert check.paper_invariant
    sat = check.satisfaction
    assert sat["paper"] == pytest.approx(sat["unshaped"], abs=1e-8)
    assert sat["potential"] == pytest.approx(sat["unshaped"], abs=1e-8)
    assert sat["unshaped"] == pytest.approx(check.pmax, abs=1e-8)
    if horizon is not None:
        assert check.rounds["unshaped"] > 1
        assert check.rounds["paper"] == pytest.approx(check.rounds["unshaped"], rel=1e-9)
        assert check.rounds["potential"] == pytest.approx(check.rounds["unshaped"], rel=1e-9)


def dawdle_model() -> ExplicitMDP:
    """Start 0: action 0 reaches an absorbing cell labelled ``a, b`` (every step
    completes a round of ``GF a & GF b``); action 1 reaches, with probability 0.6, a
    cycle ``a, -, b, -`` and otherwise a dead end."""
    transitions = [(0, 0, 1, 1.0), (0, 1, 2, 0.6), (0, 1, 6, 0.4)]
    for a in (0, 1):
        transitions += [(1, a, 1, 1.0), (2, a, 3, 1.0), (3, a, 4, 1.0), (4, a, 5, 1.0), (5, a, 2, 1.0), (6, a, 6, 1.0)]
    return ExplicitMDP.from_transitions(["x", "y"], transitions, {1: {"a", "b"}, 2: {"a"}, 4: {"b"}}, 0, n_states=7)


def test_the_papers_shaping_can_lower_the_optimal_satisfaction():
    """The bonus for entering an intermediate state each round makes the cycle through
    ``a, -, b, -`` worth about twice the ``a, b`` cell per unit of probability, so the
    shaped optimum takes the 0.6 gamble; the Markov potential keeps the optimum at 1."""
    check = shaping_check(dawdle_model(), Task("GF a & GF b"))
    assert check.pmax == pytest.approx(1.0)
    assert check.satisfaction["unshaped"] == pytest.approx(1.0)
    assert check.satisfaction["paper"] == pytest.approx(0.6)
    assert check.satisfaction["potential"] == pytest.approx(1.0)
    assert not check.paper_invariant


@pytest.mark.parametrize("seed", range(6))
def test_potential_shaping_shifts_every_value_by_the_potential(seed):
    """Random models and formulas: the potential-shaped optimum's values are the
    unshaped ones minus Φ of the state (so the optimal policies coincide), and its
    satisfaction equals the unshaped optimum's."""
    rng = np.random.default_rng(seed)
    model = random_mdp(rng, 12, ("a", "b", "c"), n_actions=3, label_p=0.25)
    task = Task(FORMULAS[seed % len(FORMULAS)])
    p = build_product(model, task)
    _, v = optimal_policy(p, *transition_returns(p))
    phi_e = task.potential_values(model.letters(task.ldgba.aps))
    _, v_shaped = optimal_policy(p, *transition_returns(p, potential=phi_e))
    live = ~p.rejected
    phi = phi_e[p.eldgba]
    np.testing.assert_allclose(v_shaped[live], v[live] - phi[live], atol=1e-9)
    check = shaping_check(model, task)
    assert check.satisfaction["potential"] == pytest.approx(check.satisfaction["unshaped"], abs=1e-8)


def test_the_potential_by_hand():
    """``F(a & F b)``: Spot's automaton marks acceptance on the loop of its ``done``
    state, so on letters with one proposition at a time the start is two steps from an
    accepting transition, the state after ``a`` one, ``done`` none (d_max = 2); with
    the letter ``{a, b}`` the start is one step from ``done`` as well (d_max = 1)."""
    task = Task("F(a & F b)")
    ldgba, auto = task.ldgba, task.automaton
    singletons = np.array([ldgba.letter(x) for x in ((), ("a",), ("b",))])
    start = auto.start(ldgba.letter(()))
    after_a = int(auto.next[start, ldgba.letter(("a",))])
    done = int(auto.next[after_a, ldgba.letter(("b",))])
    phi = task.potential_values(singletons)
    np.testing.assert_allclose(phi[[start, after_a, done]], task.potential * np.array([1 / 3, 2 / 3, 1]))
    everything = task.potential_values()
    np.testing.assert_allclose(everything[[start, after_a, done]], task.potential * np.array([0.5, 0.5, 1]))
    sinks = Task("GF(a & F b) & G !c")
    assert (sinks.potential_values()[sinks.automaton.sink] == 0).all()
    assert (sinks.potential_values()[~sinks.automaton.sink] > 0).all()


def test_augment_refuses_terminating_tasks():
    task = dataclasses.replace(Task("F a"), on_accept="terminate")
    with pytest.raises(ValueError, match="on_accept"):
        augment(task)
