"""LTL -> LDGBA -> E-LDGBA: language, structure, frontier (Eq. 9), sinks."""

from __future__ import annotations

import numpy as np
import pytest
import spot

from deepqsq.automata import ELDGBA, frontier_update, translate
from deepqsq.automata.export import eldgba_to_spot, ldgba_to_spot, to_dot, to_hoa
from deepqsq.errors import FormulaError


def random_formulas(count: int, aps: list[str], seed: int):
    gen = spot.randltl(aps, seed=seed, tree_size=(8, 25), simplify=3)
    return [next(gen) for _ in range(count)]


FORMULAS = (
    random_formulas(110, ["a", "b"], 11)
    + random_formulas(110, ["a", "b", "c"], 12)
    + random_formulas(100, ["a", "b", "c", "d"], 13)
)


def check_structure(A):
    """Definition 1: Q_D closed under letters, ε only Q_N -> Q_D, F_j ⊆ Q_D, total delta."""
    det = A.deterministic
    assert A.delta.shape == (A.n_states, 1 << len(A.aps))
    assert ((A.delta >= 0) & (A.delta < A.n_states)).all()
    assert det[A.delta[det]].all(), "a letter leaves Q_D"
    assert (A.eps[det] < 0).all(), "ε-move out of Q_D"
    targets = A.eps[A.eps >= 0]
    assert det[targets].all(), "ε-move into Q_N"
    assert not A.accepting_sets[:, ~det].any(), "accepting state outside Q_D"
    assert A.n_sets >= 1
    sink = A.sink
    assert sink[A.delta[sink]].all(), "sinks must be closed"
    viol = A.violation
    assert (A.delta[viol] == np.flatnonzero(viol)[:, None]).all(), "the violation sink must be absorbing"
    assert not A.accepting_sets[:, sink].any() and not (A.eps[sink] >= 0).any()
    assert (A.violation <= sink).all()


def test_language_equivalence_300_random_formulas():
    """Spot checks L(LDGBA) = L(phi) and L(E-LDGBA) = L(phi) (Lemma 1), ε folded."""
    assert len(FORMULAS) >= 300
    for f in FORMULAS:
        A = translate(f)
        check_structure(A)
        assert spot.are_equivalent(ldgba_to_spot(A), f), f"LDGBA language differs for {f}"
        assert spot.are_equivalent(eldgba_to_spot(ELDGBA.from_ldgba(A)), f), f"E-LDGBA language differs for {f}"


def test_unminimized_eldgba_is_equivalent_too():
    for f in FORMULAS[::10]:
        E = ELDGBA.from_ldgba(translate(f), minimize=False)
        assert spot.are_equivalent(eldgba_to_spot(E), f)


@pytest.mark.parametrize(
    "formula",
    ["FG a", "(FG a | FG b) & G !c", "GF a -> GF b", "FG a | GF b", "F G a & G F b", "(GF a -> GF b) & (GF c -> GF d)"],
)
def test_limit_deterministic_where_spot_default_is_not(formula):
    f = spot.formula(formula)
    default = spot.translate(f)  # Spot's default TGBA is nondeterministic for these
    A = translate(formula)
    check_structure(A)
    if not spot.is_deterministic(default):
        assert (~A.deterministic).any(), "a nondeterministic language needs Q_N"
    assert spot.are_equivalent(ldgba_to_spot(A), f)


def test_paper_phi1_by_hand():
    """Eq. 31: one state in Q_N, one twin per disjunct FG a / FG b, a violation sink for c."""
    A = translate("(FG a | FG b) & G !c")
    assert A.aps == ("a", "b", "c")
    assert (~A.deterministic).sum() == 1
    assert A.n_eps == 2 and A.n_sets == 1
    q0 = A.initial
    assert not A.deterministic[q0]
    a, b, c = 1, 2, 4
    twins = [int(t) for t in A.eps[q0]]
    viol = int(np.flatnonzero(A.violation)[0])
    d_a = next(t for t in twins if A.delta[t, a] == t)
    d_b = next(t for t in twins if A.delta[t, b] == t)
    assert d_a != d_b
    # In the FG a copy: a stays accepting, anything without a rejects, c violates.
    for d, letter in ((d_a, a), (d_b, b)):
        assert A.accepting_sets[0, d]
        assert A.delta[d, letter] == d
        assert A.sink[A.delta[d, 0]] and not A.violation[A.delta[d, 0]]
        assert A.delta[d, letter | c] == viol
    assert A.delta[q0, 0] == q0 and A.delta[q0, c] == viol
    assert A.unsafe_aps == ("c",)
    assert A.safety_formula == "G!c"


def test_paper_example1_formula_by_hand():
    """Example 1 of the paper: F(T1 & F(T2 & F T3)) & G !Us, one accepting set reached in order."""
    A = translate("F(T1 & F(T2 & F T3)) & G !Us")
    assert A.aps == ("T1", "T2", "T3", "Us")
    T1, T2, T3, Us = 1, 2, 4, 8
    word = [set(), {"T1"}, {"T2"}, set(), {"T3"}, set(), set()]
    states = A.run(word)
    assert not A.accepting_sets[:, states[:5]].any()  # nothing before T3 is read
    assert A.accepting_sets[0, states[-1]]  # and the accepting set recurs after it
    assert A.accepting_sets[0, A.run(word + [set()])[-1]]
    # T3 before T2 does not help; Us at any time violates.
    assert not A.accepting_sets[:, A.run([{"T1"}, {"T3"}, set(), set()])].any()
    assert A.violation[A.run([{"T1"}, {"Us"}])[-1]]
    assert A.violation[A.delta[A.initial, T1 | T2 | T3 | Us]]
    assert (~A.deterministic).sum() == 0  # a co-safety task is deterministic


def test_frontier_update_cases():
    full = 0b11
    # Visiting F1 then F2 leaves {F1}; the reverse leaves {F2}.
    t, acc, done = frontier_update(full, 0b01, full)
    assert (t, acc, done) == (0b10, True, False)
    t, acc, done = frontier_update(t, 0b10, full)
    assert (t, acc, done) == (0b01, True, True)
    t, acc, done = frontier_update(full, 0b10, full)
    t, acc, done = frontier_update(t, 0b01, full)
    assert (t, acc, done) == (0b10, True, True)
    # A state in two sets completes a round alone and restarts with all sets.
    assert frontier_update(full, 0b11, full) == (full, True, True)
    # Revisiting a set already removed earns nothing.
    assert frontier_update(0b10, 0b01, full) == (0b10, False, False)
    # f = 1: every visit is accepting and completes a round.
    assert frontier_update(0b1, 0b1, 0b1) == (0b1, True, True)
    assert frontier_update(0b1, 0b0, 0b1) == (0b1, False, False)


def test_eldgba_frontier_on_gfa_gfb():
    A = translate("GF a & GF b")
    E = ELDGBA.from_ldgba(A)
    a, b = 1, 2
    e = E.start(0)
    assert E.frontier[e] == 0b11
    e1 = E.next[e, a]
    assert E.accepting[e, a] and not E.round[e, a]
    assert E.frontier[e1] == 0b10  # F1 visited, F2 left
    assert not E.accepting[e1, a] and E.frontier[E.next[e1, a]] == 0b10
    assert E.accepting[e1, b] and E.round[e1, b]
    assert E.frontier[E.next[e1, b]] == 0b01  # the b visit opens the next round
    both = E.next[e, a | b]
    assert E.accepting[e, a | b] and E.round[e, a | b] and E.frontier[both] == 0b11


def test_sinks():
    A = translate("a U b")
    # !a & !b rejects; b accepts forever after.
    rej = A.delta[A.initial, 0]
    assert A.sink[rej] and not A.violation[rej]
    ok = A.delta[A.initial, 2]
    assert not A.sink[ok]
    assert translate("false").sink.all()
    assert not translate("true").sink.any()
    # A pure safety formula still gets an accepting set (the reward must fire).
    S = translate("G !c")
    assert S.accepting_sets[0, S.initial]
    assert S.violation[S.delta[S.initial, 1]]
    # States that can still move but never accept are sinks (Definition 3).
    U = translate("F a & G(!a -> X !a) & G !a")
    assert U.sink.all()


def test_safety_is_watched_after_the_rest_is_lost():
    """X a fails at once on an empty second letter; a later c still counts as a violation."""
    A = translate("X a & G !c")
    q = A.delta[A.delta[A.initial, 0], 0]
    assert A.sink[q] and not A.violation[q]
    assert A.violation[A.delta[q, A.letter({"c"})]]


def test_temporal_safety_part_is_monitored():
    A = translate("G(a -> X b) & GF c")
    assert spot.are_equivalent(spot.formula(A.safety_formula), spot.formula("G(a -> X b)"))
    a, b = 1, 2
    q = A.delta[A.initial, a]
    assert not A.sink[q]
    assert A.violation[A.delta[q, 0]]  # a not followed by b
    assert not A.sink[A.delta[q, b]]
    assert A.unsafe_aps == ()


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("G (a", "missing closing parenthesis"),
        ("a U U b", "syntax error"),
        ("", "empty"),
        ("{a;b}[]-> c", "not an LTL"),
    ],
)
def test_bad_formulas(text, fragment):
    with pytest.raises(FormulaError, match=fragment) as info:
        translate(text)
    assert "\n" not in str(info.value)


def test_too_many_propositions():
    with pytest.raises(FormulaError, match="at most"):
        translate(" & ".join(f"F p{i}" for i in range(17)))


def test_exports():
    A = translate("(FG a | FG b) & G !c")
    hoa = to_hoa(A)
    assert hoa.startswith("HOA: v1")
    back = spot.automaton(hoa)
    assert spot.are_equivalent(back, spot.formula("(FG a | FG b) & G !c"))
    dot = to_dot(A)
    assert dot.startswith("digraph") and "style=dashed" in dot and "ε0" in dot


@pytest.mark.parametrize("limit, what", [(7, "deterministic automaton"), (9, "LDGBA")])
def test_automaton_size_limit_is_one_line(limit, what):
    from deepqsq.errors import FormulaError
    from deepqsq.product import Task

    formula = "(F a & F b & F c) & GF d & G !u"  # 8 deterministic states, 10 LDGBA states
    Task(formula, max_automaton_states=10)
    with pytest.raises(FormulaError, match=f"formula's {what} has more than {limit} states") as info:
        Task(formula, max_automaton_states=limit)
    assert "\n" not in str(info.value) and "task.max_automaton_states" in str(info.value)


def test_eldgba_size_limit():
    from deepqsq.automata.eldgba import ELDGBA
    from deepqsq.errors import FormulaError

    ldgba = translate("GF a & GF b & GF c & G !u")  # 8 (state, frontier) pairs
    assert ELDGBA.from_ldgba(ldgba, max_states=8).n_states == 8
    with pytest.raises(FormulaError, match="E-LDGBA has more than 7 states"):
        ELDGBA.from_ldgba(ldgba, max_states=7)
