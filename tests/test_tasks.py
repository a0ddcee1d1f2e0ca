"""The task registry and the reward machines of the Reward Machines benchmark.

Each registered machine's language (its accepting runs over the environment's letters,
with the published semantics for letters no edge matches) equals its formula's,
checked with Spot; a wrong formula is told apart; the machine semantics by hand.
"""

from __future__ import annotations

import itertools

import pytest

from deepqsq.errors import ConfigError
from deepqsq.tasks import TASKS, RewardMachine, get_task
from deepqsq.tasks.registry import OFFICE_LETTERS

spot = pytest.importorskip("spot")


def _office_props() -> tuple[str, ...]:
    from envs.rm.office import OBJECTS

    return tuple(sorted(OBJECTS))


def _letters(props, several: bool) -> list[frozenset[str]]:
    """The env's alphabet: one proposition or none per step in the grid worlds; any
    set of colours in the Water world (several balls can be touched at once)."""
    if several:
        return [frozenset(c) for r in range(len(props) + 1) for c in itertools.combinations(props, r)]
    return [frozenset(), *(frozenset([p]) for p in props)]


def _alphabet_formula(props, several: bool) -> str:
    pairs = [f"!({p} & {q})" for p, q in itertools.combinations(props, 2)]
    return "G(" + " & ".join(pairs) + ")" if pairs and not several else "1"


def _machine_and_props(spec):
    rm = RewardMachine.parse(spec.machine, dict(spec.rename))
    props = _office_props() if spec.env.endswith("OfficeWorld-v0") else tuple(sorted(rm.propositions))
    return rm, props, spec.env.endswith("WaterWorld-v0")


def _equivalent(rm: RewardMachine, props, formula: str, several: bool, fall_off_pays: bool = False) -> bool:
    a = rm.automaton(props, _letters(props, several), fall_off_pays)
    b = spot.translate(f"({formula}) & {_alphabet_formula(props, several)}")
    return spot.are_equivalent(a, b)


@pytest.mark.parametrize("name", [n for n, t in TASKS.items() if t.machine is not None])
def test_the_formula_has_the_machines_language(name):
    spec = get_task(name)
    rm, props, several = _machine_and_props(spec)
    used = {str(ap) for ap in spot.atomic_prop_collect(spot.formula(spec.formula))}
    assert used <= set(props) and rm.propositions <= set(props)
    assert _equivalent(rm, props, spec.formula, several, spec.fall_off_pays), name


@pytest.mark.parametrize("name", [n for n, t in TASKS.items() if t.machine is not None])
def test_the_formula_derived_from_a_machine_has_its_language(name):
    from deepqsq.tasks.reward_machine import machine_to_ltl

    spec = get_task(name)
    rm, props, several = _machine_and_props(spec)
    derived = machine_to_ltl(rm, spec.fall_off_pays)
    assert _equivalent(rm, props, derived, several, spec.fall_off_pays), name


@pytest.mark.parametrize("name", [n for n, t in TASKS.items() if t.machine is not None and not t.fall_off_pays])
def test_a_falloff_task_exists_where_the_published_reading_differs(name):
    """The ``-falloff`` variants are exactly the tasks whose language the published
    code's reward for a fall-off changes (a plant in the Office, a wrong colour late in
    Water t9 and t10)."""
    spec = get_task(name)
    rm, props, several = _machine_and_props(spec)
    letters = _letters(props, several)
    same = spot.are_equivalent(rm.automaton(props, letters), rm.automaton(props, letters, True))
    assert same == (f"{name}-falloff" not in TASKS), name
    if not same:
        variant = get_task(f"{name}-falloff")
        assert variant.machine == spec.machine and variant.number == spec.number
        assert not _equivalent(rm, props, variant.formula, several)  # the readings differ


def test_a_machine_with_a_cycle_has_no_derived_formula():
    from deepqsq.tasks.reward_machine import machine_to_ltl

    edges = [(0, 1, "a", 0), (1, 0, "b", 0), (1, 2, "c", 1)]
    text = "0\n[2]\n" + "\n".join(f"({u},{v},'{f}',ConstantRewardFunction({r}))" for u, v, f, r in edges)
    with pytest.raises(ValueError, match="a cycle through state 0"):
        machine_to_ltl(RewardMachine.parse(text))


@pytest.mark.parametrize(
    "name, wrong",
    [
        ("office/t3", "F(coffee & F(mail & F office)) | F(mail & F(coffee & F office))"),  # plants allowed
        ("office/t1", "!plant U (coffee & (!plant U office)) | !plant U office"),
        ("craft/t6", "F(a & F(b & F(d & F c))) | F(a & F(d & F(b & F c)))"),  # one order missing
        ("craft/t10", "F(a & F(c & F(f & F(b & F h)))) | F(f & F(a & F(c & F(h & F b))))"),
        ("water/t4", "F(a & X F b) & F(c & X F d)"),  # wrong where two colours are touched at once
        ("water/t10", "F(d & X F(e & X F f))"),  # other colours allowed
    ],
)
def test_a_wrong_formula_is_told_apart(name, wrong):
    rm, props, several = _machine_and_props(get_task(name))
    assert not _equivalent(rm, props, wrong, several)


def test_no_registered_machine_has_two_edges_from_a_state_into_terminal_states():
    """Where it had, the published code would keep only the last edge's formula there
    (one entry per pair of states, all terminal states one), and our semantics, which
    test every edge, would differ from it."""
    for name, spec in TASKS.items():
        if spec.machine is None:
            continue
        rm = RewardMachine.parse(spec.machine, dict(spec.rename))
        into = [e.src for e in rm.edges if e.dst in rm.terminal]
        assert len(into) == len(set(into)), name


def test_the_fall_off_reward_is_the_last_edge_into_a_terminal_state():
    edges = [(0, 1, "a", 0), (0, 2, "b", 1), (0, 3, "c", 0.5), (0, 0, "!a & !b & !c & !d", 0)]
    text = "0\n[1, 2, 3]\n" + "\n".join(f"({u},{v},'{f}',ConstantRewardFunction({r}))" for u, v, f, r in edges)
    rm = RewardMachine.parse(text)
    assert rm.fall_off_reward(0) == 0.5  # the last of the three, whatever the others pay
    assert rm.step(0, frozenset({"d"}), fall_off_pays=True) == (None, 0.5, True)
    assert rm.step(0, frozenset({"d"})) == (None, 0.0, True)


def test_the_machine_semantics_by_hand():
    rm = RewardMachine.parse(get_task("office/t3").machine, OFFICE_LETTERS)
    assert rm.initial == 0 and rm.terminal == {1} and rm.states == (0, 2, 3, 4)
    assert rm.step(0, frozenset()) == (0, 0.0, False)
    assert rm.step(0, frozenset({"office"})) == (0, 0.0, False)  # the office before anything: stay
    assert rm.step(0, frozenset({"coffee"})) == (3, 0.0, False)
    assert rm.step(3, frozenset({"mail"})) == (4, 0.0, False)
    assert rm.step(4, frozenset({"office"})) == (None, 1.0, True)  # done, reward 1
    assert rm.step(4, frozenset({"plant"})) == (None, 0.0, True)  # no edge holds: ends, reward 0
    assert rm.step(4, frozenset({"plant"}), fall_off_pays=True) == (None, 1.0, True)  # as published
    assert rm.step(0, frozenset({"plant"}), fall_off_pays=True) == (None, 0.0, True)  # no edge into the end
    assert rm.fall_off_reward(4) == 1.0 and rm.fall_off_reward(0) == 0.0
    assert rm.step(0, frozenset({"coffee", "mail"})) == (2, 0.0, False)  # the first edge in file order
    assert rm.propositions == {"coffee", "mail", "office", "plant"}


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("0\n[1]\n", "needs an initial state"),
        ("x\n[1]\n(0,1,'a',ConstantRewardFunction(1))", "line 1"),
        ("0\n1\n(0,1,'a',ConstantRewardFunction(1))", "line 2"),
        ("0\n[1]\n(0,1,'a',Reward(1))", "line 3"),
        ("0\n[1]\n(0,1,'a+b',ConstantRewardFunction(1))", "'a+b' is not a literal"),
    ],
)
def test_a_bad_machine_is_a_one_line_error(text, fragment):
    with pytest.raises(ConfigError, match=fragment.replace("(", r"\(").replace("+", r"\+")) as err:
        RewardMachine.parse(text)
    assert "\n" not in str(err.value)


def test_an_unknown_task_name_is_refused_with_a_hint():
    with pytest.raises(ConfigError, match=r"'office/t5' is not a registered task.*did you mean 'office/t"):
        get_task("office/t5")


def test_the_tasks_command_lists_names_in_one_column_and_the_reading_in_json(capsys):
    import json

    from deepqsq.cli import main

    assert main(["tasks", "office"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [ln.split()[0] for ln in lines[::2]]
    assert names == [n for n in TASKS if n.startswith("office/")] and "office/t3-falloff" in names
    column = {ln.index("deepqsq/") for ln in lines[::2]}
    assert len(column) == 1  # the environments line up after the longest name
    assert main(["tasks", "--json", "water"]) == 0
    rows = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert {r["name"]: r["fall_off_pays"] for r in rows}["water/t10-falloff"] is True
    assert {r["name"]: r["fall_off_pays"] for r in rows}["water/t10"] is False
    assert main(["tasks", "kitchen"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no suite 'kitchen'" in err[0]
