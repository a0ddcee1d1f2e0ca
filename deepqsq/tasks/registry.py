"""The task registry: named LTL tasks a config can use (``task.name``).

Each entry is a formula in Spot syntax over an environment's propositions, with where
it comes from. The Reward Machines benchmark's tasks (``office/t1`` ... ``office/t4``,
``craft/t1`` ... ``craft/t10``, ``water/t1`` ... ``water/t10``) carry their published machine too
(:mod:`deepqsq.tasks.machines`), and ``tests/test_tasks.py`` proves each translation:
the language of the machine (:meth:`~deepqsq.tasks.reward_machine.RewardMachine.automaton`)
over the environment's letters equals the formula's, checked with Spot.

Where the published code's reward for a step no edge matches (its issue 50, which we
read as a bug: a plant or a wrong ball fails our tasks) changes a task's language, a
``-falloff`` variant reads the machine as the published code runs it: ``office/t1-falloff``
... ``office/t4-falloff``, ``water/t9-falloff``, ``water/t10-falloff``. The published
optimal constants were computed on that reading (docs/reward_machines.md).

The benchmark's tasks are co-safe: done after a finite prefix. Run them with
``task.on_accept: terminate`` to end an episode when the task is done, as the
benchmark's episodes end.
"""

from __future__ import annotations

from dataclasses import dataclass

from deepqsq.errors import ConfigError
from deepqsq.tasks.machines import CRAFT, OFFICE, WATER
from deepqsq.tasks.reward_machine import RewardMachine, machine_to_ltl

OFFICE_LETTERS = {"e": "mail", "f": "coffee", "g": "office", "n": "plant"}
"""Office: the published letters and our proposition names (``a`` - ``d`` are kept)."""


@dataclass(frozen=True)
class TaskSpec:
    """A registered task.

    Attributes:
        name: ``suite/task``.
        env: The environment id the task is written for.
        formula: LTL in Spot syntax over the environment's propositions.
        description: What it asks, in words.
        machine: The published reward machine's text, or None.
        rename: The machine's letters that the environment names differently.
        fall_off_pays: The machine read as the published code runs it: a step no edge
            matches is paid the reward of the state's edge into the terminal state
            (:meth:`~deepqsq.tasks.reward_machine.RewardMachine.fall_off_reward`). The
            ``-falloff`` tasks; the published optimal constants were computed on it.

    """

    name: str
    env: str
    formula: str
    description: str
    machine: str | None = None
    rename: tuple[tuple[str, str], ...] = ()
    fall_off_pays: bool = False

    @property
    def number(self) -> int:
        """The task's number in its suite (``office/t3-falloff``: 3)."""
        return int(self.name.split("/")[1].split("-")[0][1:])


def _seq(*props: str) -> str:
    """``F(p1 & F(p2 & ... F pn))``: the propositions in this order."""
    out = props[-1]
    for p in reversed(props[:-1]):
        out = f"{p} & F({out})" if " " in out else f"{p} & F {out}"
    return f"F({out})"


def _orders(*orders: tuple[str, ...]) -> str:
    return " | ".join(_seq(*o) for o in orders)


def _avoid(props: tuple[str, ...], avoid: str, falloff: bool = False) -> str:
    """``!avoid U (p1 & (!avoid U (p2 & ...)))``: in this order, never ``avoid`` before the end.

    With ``falloff`` the last step is ``F(pn | avoid)``: ``avoid`` then completes the task too.
    """
    out = f"F({props[-1]} | {avoid})" if falloff else props[-1]
    for p in reversed(props[:-1]):
        out = f"{p} & (!{avoid} U {out})" if " " not in out else f"{p} & (!{avoid} U ({out}))"
    return f"!{avoid} U ({out})" if " " in out else f"!{avoid} U {out}"


_OFFICE = "deepqsq/OfficeWorld-v0"
_CRAFT = "deepqsq/CraftWorld-v0"
_WATER = "deepqsq/WaterWorld-v0"
_COLOURS = "abcdef"


def _alone(p: str) -> str:
    """``p`` and no other colour (the Water world reports several at once)."""
    return "(" + " & ".join(c if c == p else f"!{c}" for c in _COLOURS) + ")"


_NONE = "(" + " & ".join(f"!{c}" for c in _COLOURS) + ")"


def _strict(*props: str, then: str | None = None) -> str:
    """The colours alone in this order, and nothing else touched in between.

    ``then``, when given, must also hold where the last of them is touched (e.g.
    ``X F(...)``: something after it).
    """
    out = _alone(props[-1]) if then is None else f"{_alone(props[-1])} & {then}"
    for p in reversed(props[:-1]):
        out = f"{_alone(p)} & X({_NONE} U ({out}))"
    return f"{_NONE} U ({out})"


def _derived(name: str) -> str:
    """The formula derived from the published machine (:func:`machine_to_ltl`)."""
    return machine_to_ltl(RewardMachine.parse(WATER[name]))


_ORENAME = tuple(OFFICE_LETTERS.items())

_ENTRIES = [
    TaskSpec(
        "office/t1",
        _OFFICE,
        _avoid(("coffee", "office"), "plant"),
        "coffee, then the office; never a plant on the way",
        OFFICE["t1"],
        _ORENAME,
    ),
    TaskSpec(
        "office/t2",
        _OFFICE,
        _avoid(("mail", "office"), "plant"),
        "the mail, then the office; never a plant on the way",
        OFFICE["t2"],
        _ORENAME,
    ),
    TaskSpec(
        "office/t3",
        _OFFICE,
        f"({_avoid(('coffee', 'mail', 'office'), 'plant')}) | ({_avoid(('mail', 'coffee', 'office'), 'plant')})",
        "coffee and the mail in either order, then the office; never a plant on the way (the single task)",
        OFFICE["t3"],
        _ORENAME,
    ),
    TaskSpec(
        "office/t4",
        _OFFICE,
        _avoid(("a", "b", "c", "d"), "plant"),
        "patrol a, b, c, d in this order; never a plant on the way",
        OFFICE["t4"],
        _ORENAME,
    ),
    TaskSpec("craft/t1", _CRAFT, _seq("a", "b"), "a, then b", CRAFT["t1"]),
    TaskSpec("craft/t2", _CRAFT, _seq("a", "c"), "a, then c", CRAFT["t2"]),
    TaskSpec("craft/t3", _CRAFT, _seq("d", "e"), "d, then e", CRAFT["t3"]),
    TaskSpec("craft/t4", _CRAFT, _seq("d", "b"), "d, then b", CRAFT["t4"]),
    TaskSpec(
        "craft/t5",
        _CRAFT,
        _orders(("a", "f", "e"), ("f", "a", "e")),
        "a and f in either order, then e",
        CRAFT["t5"],
    ),
    TaskSpec(
        "craft/t6",
        _CRAFT,
        _orders(("a", "b", "d", "c"), ("a", "d", "b", "c"), ("d", "a", "b", "c")),
        "a then b, and d at any point of that, then c",
        CRAFT["t6"],
    ),
    TaskSpec(
        "craft/t7",
        _CRAFT,
        _orders(("a", "c", "f", "b"), ("a", "f", "c", "b"), ("f", "a", "c", "b")),
        "a then c, and f at any point of that, then b",
        CRAFT["t7"],
    ),
    TaskSpec(
        "craft/t8",
        _CRAFT,
        _orders(("a", "f", "c"), ("f", "a", "c")),
        "a and f in either order, then c",
        CRAFT["t8"],
    ),
    TaskSpec(
        "craft/t9",
        _CRAFT,
        _orders(("a", "f", "e", "g"), ("f", "a", "e", "g")),
        "a and f in either order, then e, then g",
        CRAFT["t9"],
    ),
    TaskSpec(
        "craft/t10",
        _CRAFT,
        _orders(("a", "c", "f", "b", "h"), ("a", "f", "c", "b", "h"), ("f", "a", "c", "b", "h")),
        "a then c, and f at any point of that, then b, then h (the single task)",
        CRAFT["t10"],
    ),
]

_THEN = "F({} & X F {})"
_ENTRIES += [
    TaskSpec("water/t1", _WATER, _THEN.format("a", "b"), "red, then green", WATER["t1"]),
    TaskSpec("water/t2", _WATER, _THEN.format("c", "d"), "blue, then yellow", WATER["t2"]),
    TaskSpec("water/t3", _WATER, _THEN.format("e", "f"), "cyan, then magenta", WATER["t3"]),
    TaskSpec(
        "water/t4",
        _WATER,
        _derived("t4"),
        "red then green, and blue then yellow, interleaved in any way (formula derived from the machine: "
        "colours touched at once count in the machine's order)",
        WATER["t4"],
    ),
    TaskSpec(
        "water/t5",
        _WATER,
        _derived("t5"),
        "blue then yellow, and cyan then magenta, interleaved (derived from the machine)",
        WATER["t5"],
    ),
    TaskSpec(
        "water/t6",
        _WATER,
        _derived("t6"),
        "red then green, and cyan then magenta, interleaved (derived from the machine)",
        WATER["t6"],
    ),
    TaskSpec(
        "water/t7",
        _WATER,
        _derived("t7"),
        "red then green, blue then yellow, and cyan then magenta, interleaved (derived from the machine)",
        WATER["t7"],
    ),
    TaskSpec(
        "water/t8",
        _WATER,
        _derived("t8"),
        "red, green, blue in order, and yellow, cyan, magenta in order, interleaved (derived from the machine)",
        WATER["t8"],
    ),
    TaskSpec("water/t9", _WATER, _strict("a", "b", "c"), "red, green, blue, touching nothing else", WATER["t9"]),
    TaskSpec(
        "water/t10",
        _WATER,
        _strict("d", "e", "f"),
        "yellow, cyan, magenta, touching nothing else (the single task)",
        WATER["t10"],
    ),
]


def _falloff(name: str, formula: str, asks: str) -> TaskSpec:
    """``name-falloff``: the task as the published code pays it (a step no edge matches,
    from a state whose edge into the terminal state pays, completes it; the repository's
    issue 50). ``tests/test_tasks.py`` proves ``formula`` has that machine's language.
    """
    base = next(t for t in _ENTRIES if t.name == name)
    note = " (the published code's fall-off)"
    return TaskSpec(f"{name}-falloff", base.env, formula, asks + note, base.machine, base.rename, fall_off_pays=True)


_ANY = "(" + " | ".join(_COLOURS) + ")"
_ENTRIES += [
    _falloff(
        "office/t1",
        _avoid(("coffee", "office"), "plant", falloff=True),
        "coffee, then the office or a plant; never a plant before the coffee",
    ),
    _falloff(
        "office/t2",
        _avoid(("mail", "office"), "plant", falloff=True),
        "the mail, then the office or a plant; never a plant before the mail",
    ),
    _falloff(
        "office/t3",
        f"({_avoid(('coffee', 'mail', 'office'), 'plant', True)}) | "
        f"({_avoid(('mail', 'coffee', 'office'), 'plant', True)})",
        "coffee and the mail in either order, then the office or a plant; never a plant before both",
    ),
    _falloff(
        "office/t4",
        _avoid(("a", "b", "c", "d"), "plant", falloff=True),
        "patrol a, b, c, then d or a plant; never a plant before c",
    ),
    _falloff(
        "water/t9",
        _strict("a", "b", then=f"X F{_ANY}"),
        "red, then green, touching nothing else, then any colour",
    ),
    _falloff(
        "water/t10",
        _strict("d", "e", then=f"X F{_ANY}"),
        "yellow, then cyan, touching nothing else, then any colour",
    ),
]

TASKS: dict[str, TaskSpec] = {t.name: t for t in _ENTRIES}
"""Every registered task by name."""


def get_task(name: str) -> TaskSpec:
    """The registered task ``name``.

    Raises:
        ConfigError: An unknown name (the message lists the suites and a close match).

    """
    try:
        return TASKS[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(str(name), TASKS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        suites = sorted({n.split("/")[0] for n in TASKS})
        raise ConfigError(
            f"task.name = {name!r} is not a registered task ({', '.join(suites)}: see `deepqsq tasks`){hint}"
        ) from None
