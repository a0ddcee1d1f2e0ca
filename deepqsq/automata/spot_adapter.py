"""The one place that talks to Spot (PyPI ``spottl``, ``import spot``).

Everything Spot gives us is turned into numpy tables here: formulas are parsed and
checked, automata are read edge by edge and each edge condition (a BDD) becomes the
set of letters it admits. A *letter* is an integer bit mask over a fixed, sorted
tuple of atomic propositions: bit ``i`` is set iff ``aps[i]`` holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from deepqsq.errors import FormulaError, one_line


def _spot() -> Any:
    import spot  # heavy, imported on first use

    return spot


def parse_formula(text: Any) -> Any:
    """Parse an LTL formula with Spot.

    Args:
        text: The formula in Spot's syntax (``G``, ``F``, ``X``, ``U``, ``R``, ``W``,
            ``M``, ``&``, ``|``, ``!``, ``->``, ``<->``, ``xor``), or a ``spot.formula``.

    Returns:
        The ``spot.formula``.

    Raises:
        FormulaError: When the text does not parse or is not an LTL formula.

    """
    spot = _spot()
    if isinstance(text, spot.formula):
        f = text
    else:
        if not isinstance(text, str) or not text.strip():
            raise FormulaError("formula: empty formula")
        try:
            f = spot.formula(text)
        except SyntaxError as exc:
            raise FormulaError(f"formula {text!r} does not parse: {_first_error(str(exc))}") from None
    if not f.is_ltl_formula():
        raise FormulaError(f"formula {str(f)!r} is not an LTL formula (SEREs and PSL are not supported)")
    return f


def _first_error(message: str) -> str:
    """The first diagnostic of Spot's multi-line parse error, with its column."""
    lines = message.splitlines()
    column = None
    for ln in lines:
        if ln.startswith(">>> "):
            continue
        if ln.strip() and set(ln.strip()) == {"^"}:
            if column is None:
                column = len(ln) - len(ln.lstrip()) - 4 + 1
            continue
        if ln.strip():
            return one_line(ln) + (f" (column {column})" if column else "")
    return "syntax error"


def atomic_propositions(f: Any) -> tuple[str, ...]:
    """The formula's atomic propositions, sorted by name (the letter bit order)."""
    return tuple(sorted(str(p.ap_name()) for p in _spot().atomic_prop_collect(f)))


def safety_conjuncts(f: Any) -> list[Any]:
    """The top-level conjuncts ``G psi`` of ``f`` that are safety properties.

    For a task ``phi_g & G phi_safe`` these are the ``G phi_safe`` parts whose
    violation is detected after a finite prefix.
    """
    spot = _spot()
    parts = list(f) if f.kind() == spot.op_And else [f]
    return [p for p in parts if p.kind() == spot.op_G and p.is_syntactic_safety()]


@dataclass(frozen=True)
class DetTables:
    """A deterministic automaton read into tables over letters.

    Attributes:
        succ: int32 array ``(n_states, n_letters)``: successor, or -1 where Spot has
            no edge (the word is rejected).
        marks: int64 array ``(n_states, n_letters)``: acceptance marks of that edge as a
            bit mask over Spot's colours.
        initial: The initial state.
        acceptance: The ``spot.acc_code`` of the automaton.
        num_sets: Number of colours.

    """

    succ: np.ndarray
    marks: np.ndarray
    initial: int
    acceptance: Any
    num_sets: int


def letter_cubes(aut: Any, aps: tuple[str, ...]) -> list[Any]:
    """One BDD cube per letter over ``aps`` (restricted to the APs ``aut`` uses)."""
    import buddy

    used = {str(p.ap_name()) for p in aut.ap()}
    variables = [(i, aut.register_ap(p)) for i, p in enumerate(aps) if p in used]
    cubes = []
    for letter in range(1 << len(aps)):
        cube = buddy.bddtrue
        for i, var in variables:
            lit = buddy.bdd_ithvar(var) if (letter >> i) & 1 else buddy.bdd_nithvar(var)
            cube = buddy.bdd_and(cube, lit)
        cubes.append(cube)
    return cubes


def read_deterministic(aut: Any, aps: tuple[str, ...]) -> DetTables:
    """Read a deterministic Spot automaton into successor and mark tables.

    Raises:
        RuntimeError: If the automaton has two edges for one letter (an internal error:
            Spot returned a nondeterministic automaton).

    """
    import buddy

    cubes = letter_cubes(aut, aps)
    n, n_letters = aut.num_states(), 1 << len(aps)
    succ = np.full((n, n_letters), -1, dtype=np.int32)
    marks = np.zeros((n, n_letters), dtype=np.int64)
    for s in range(n):
        for e in aut.out(s):
            m = 0
            for c in e.acc.sets():
                m |= 1 << int(c)
            for letter, cube in enumerate(cubes):
                if buddy.bdd_and(e.cond, cube) != buddy.bddfalse:
                    if succ[s, letter] != -1:
                        raise RuntimeError("Spot returned a nondeterministic automaton")
                    succ[s, letter] = e.dst
                    marks[s, letter] = m
    return DetTables(
        succ=succ,
        marks=marks,
        initial=int(aut.get_init_state_number()),
        acceptance=aut.get_acceptance(),
        num_sets=int(aut.num_sets()),
    )


def translate_deterministic(f: Any) -> Any:
    """Spot's deterministic automaton with generic (Emerson-Lei) acceptance for ``f``."""
    spot = _spot()
    aut = spot.translate(f, "generic", "deterministic")
    if not spot.is_deterministic(aut):  # pragma: no cover - never seen (docs/paper.md, automata)
        raise RuntimeError(f"Spot did not return a deterministic automaton for {f}")
    return aut


def translate_monitor(f: Any) -> Any:
    """A deterministic monitor of the safety formula ``f`` (a missing edge = violation)."""
    return _spot().translate(f, "monitor", "deterministic")


def acceptance_disjuncts(acc: Any) -> list[tuple[int, tuple[int, ...]]] | None:
    """Split an acceptance condition into ``Fin(E) & Inf(i_1) & ... & Inf(i_k)`` terms.

    Returns:
        ``None`` when the condition is already generalized Büchi (no Fin at all), else
        one ``(fin_mask, inf_colours)`` pair per disjunct of its disjunctive normal
        form; an empty list when the condition is ``f`` (false).

    """
    if acc.is_f():
        return []
    dnf = acc.to_dnf()
    terms = []
    for d in dnf.top_disjuncts():
        if d.is_f():
            continue
        inf, fin = d.used_inf_fin_sets()
        for c in d.top_conjuncts():
            cinf, cfin = c.used_inf_fin_sets()
            if len(list(cfin.sets())) > 1:  # a Fin over several sets means Fin(a) | Fin(b)
                raise RuntimeError(f"unexpected acceptance term {c} in DNF {dnf}")
        fin_mask = 0
        for c in fin.sets():
            fin_mask |= 1 << int(c)
        terms.append((fin_mask, tuple(int(c) for c in inf.sets())))
    if all(fin == 0 for fin, _ in terms) and len(terms) <= 1:
        return None
    return terms


def letters_to_formula_text(letters: np.ndarray, aps: tuple[str, ...]) -> str:
    """A compact propositional formula for a set of letters (a bool mask over letters)."""
    spot = _spot()
    import buddy

    letters = np.asarray(letters, dtype=bool)
    if letters.all():
        return "1"
    if not letters.any():
        return "0"
    d = spot.make_bdd_dict()
    aut = spot.make_twa_graph(d)
    for p in aps:
        aut.register_ap(p)
    cubes = letter_cubes(aut, aps)
    cond = buddy.bddfalse
    for letter in np.flatnonzero(letters):
        cond = buddy.bdd_or(cond, cubes[int(letter)])
    return str(spot.bdd_to_formula(cond, d))
