"""Reward machines in the published text format, their semantics, and their language.

The Reward Machines benchmark (Toro Icarte et al., JAIR 2022) gives each task as a
text file:

* line 1: the initial machine state (an integer; ``#`` starts a comment);
* line 2: the list of terminal states, e.g. ``[2]``;
* every other line an edge ``(u1, u2, 'formula', ConstantRewardFunction(r))``.

Semantics (the published ones, which this module reproduces without their code): in
state ``u`` the machine reads the propositions true after a move (a set of letters) and
takes the first edge of ``u``, in file order, whose formula holds; formulas are
disjunctions (``|``, loosest) of conjunctions (``&``) of literals (``p``, ``!p``,
``True``, ``False``). If no edge holds, the machine falls into the terminal state and
the episode ends with reward 0. The published code then pays the reward of ``u``'s
edge into the terminal state (its open issue 50): we read that as a bug, and
``fall_off_pays=True`` reproduces it (the ``-falloff`` tasks of the registry; see
docs/reward_machines.md). With one-character propositions, as published, the published
test "the letter occurs in the label string" is membership. Edges out of terminal states are ignored.

A run of the machine *accepts* when it enters a terminal state by an edge of positive
reward: the task is done. :meth:`RewardMachine.automaton` builds the Büchi automaton of
the words (one letter per move) whose run accepts, followed by anything, over a given
alphabet of letters; the task registry's tests compare it with the language of each
task's LTL formula with Spot.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from deepqsq.errors import ConfigError

_EDGE = re.compile(
    r"^\(\s*(-?\d+)\s*,\s*(-?\d+)\s*,\s*'([^']*)'\s*,\s*ConstantRewardFunction\(\s*(-?[0-9.eE+-]+)\s*\)\s*\)$"
)
_LITERAL = re.compile(r"^!?[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Edge:
    """One edge of a reward machine: from ``src`` to ``dst`` when ``formula`` holds."""

    src: int
    dst: int
    formula: str
    reward: float


@dataclass(frozen=True)
class RewardMachine:
    """A reward machine with constant rewards.

    Attributes:
        initial: The initial state.
        terminal: The terminal states.
        edges: The edges in file order (edges out of terminal states dropped).

    """

    initial: int
    terminal: frozenset[int]
    edges: tuple[Edge, ...]

    @classmethod
    def parse(cls, text: str, rename: Mapping[str, str] | None = None) -> RewardMachine:
        """Read the published text format.

        Args:
            text: The file's text.
            rename: Proposition names to replace in the formulas (e.g. ``{"f": "coffee"}``).

        Raises:
            ConfigError: Naming the line that does not parse.

        """
        lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
        lines = [ln for ln in lines if ln]
        if len(lines) < 3:
            raise ConfigError("reward machine: needs an initial state, a terminal list and at least one edge")
        try:
            initial = int(lines[0])
        except ValueError:
            raise ConfigError(f"reward machine line 1 {lines[0]!r}: not an initial state") from None
        m = re.fullmatch(r"\[\s*(-?\d+(?:\s*,\s*-?\d+)*)?\s*,?\s*\]", lines[1])
        if m is None:
            raise ConfigError(f"reward machine line 2 {lines[1]!r}: not a list of terminal states")
        terminal = frozenset(int(x) for x in re.findall(r"-?\d+", lines[1]))
        rename = dict(rename or {})
        edges = []
        for i, line in enumerate(lines[2:], start=3):
            e = _EDGE.match(line)
            if e is None:
                raise ConfigError(
                    f"reward machine line {i} {line!r}: not an edge (u1, u2, 'formula', ConstantRewardFunction(r))"
                )
            src, dst, formula, reward = int(e[1]), int(e[2]), e[3], float(e[4])
            _check_formula(formula, i)
            if src in terminal:
                continue
            edges.append(Edge(src, dst, _rename(formula, rename), reward))
        return cls(initial=initial, terminal=terminal, edges=tuple(edges))

    @property
    def states(self) -> tuple[int, ...]:
        """The non-terminal states, sorted."""
        found = {self.initial} | {e.src for e in self.edges} | {e.dst for e in self.edges}
        return tuple(sorted(found - self.terminal))

    @property
    def propositions(self) -> frozenset[str]:
        """Every proposition the formulas name."""
        out = set()
        for e in self.edges:
            for lit in re.split(r"[|&]", e.formula):
                lit = lit.strip().lstrip("!")
                if lit not in ("True", "False"):
                    out.add(lit)
        return frozenset(out)

    def fall_off_reward(self, u: int) -> float:
        """What the published code pays when no edge of ``u`` holds: the reward of
        ``u``'s last edge (in file order) into a terminal state, 0 if it has none (the
        code keeps one reward per pair of states, and every terminal state is one).

        The same code also keeps one *formula* per such pair, so of two edges from ``u``
        into terminal states it would test only the last. This class tests both; the two
        agree on every registered machine, none of which has two such edges (a test
        checks that).
        """
        into = [e.reward for e in self.edges if e.src == u and e.dst in self.terminal]
        return into[-1] if into else 0.0

    def step(self, u: int, letter: frozenset[str], fall_off_pays: bool = False) -> tuple[int | None, float, bool]:
        """``(u', reward, done)`` after reading ``letter`` in state ``u``; ``u'`` is None
        when the machine ends (a terminal state, or no edge holds: reward 0, or
        :meth:`fall_off_reward` with ``fall_off_pays``).
        """
        for e in self.edges:
            if e.src == u and holds(e.formula, letter):
                if e.dst in self.terminal:
                    return None, e.reward, True
                return e.dst, e.reward, False
        return None, self.fall_off_reward(u) if fall_off_pays else 0.0, True

    def automaton(self, aps: Iterable[str], letters: Iterable[frozenset[str]], fall_off_pays: bool = False):
        """The Spot Büchi automaton of the accepted words over ``letters``.

        States: the machine's non-terminal states, an accepting sink (the task done:
        the terminal state entered by an edge of positive reward) and nothing else (a
        run that ends otherwise is rejected); edges only on the given letters, so the
        language is a subset of ``letters^ω``.

        Args:
            aps: The atomic propositions of the automaton (every proposition of the
                letters and the formulas).
            letters: The alphabet: the sets of propositions the environment reports.
            fall_off_pays: A step no edge matches is paid as the published code pays it
                (:meth:`fall_off_reward`), so it completes the task where that is positive.

        """
        import buddy
        import spot

        aps = tuple(aps)
        aut = spot.make_twa_graph(spot._bdd_dict)  # the dictionary spot.translate uses, so that they compare
        var = {p: aut.register_ap(p) for p in aps}
        aut.set_buchi()
        index = {u: i for i, u in enumerate(self.states)}
        done = aut.new_states(len(index) + 1) + len(index)
        aut.set_init_state(index[self.initial])

        def cube(letter: frozenset[str]):
            c = buddy.bddtrue
            for p in aps:
                c = buddy.bdd_and(c, buddy.bdd_ithvar(var[p]) if p in letter else buddy.bdd_nithvar(var[p]))
            return c

        letters = [frozenset(x) for x in letters]
        for letter in letters:
            unknown = set(letter) - set(aps)
            if unknown:
                raise ValueError(f"letter {sorted(letter)} uses {sorted(unknown)}, not among the automaton's APs")
            aut.new_edge(done, done, cube(letter), [0])
            for u, i in index.items():
                nxt, reward, ended = self.step(u, letter, fall_off_pays)
                if not ended:
                    aut.new_edge(i, index[nxt], cube(letter))
                elif reward > 0:
                    aut.new_edge(i, done, cube(letter))
        aut.merge_edges()
        return aut


def _spot_condition(formula: str) -> str:
    """A published edge formula in Spot syntax (``|`` of ``&`` of literals)."""
    clauses = []
    for clause in formula.split("|"):
        lits = [lit.strip().replace("True", "1").replace("False", "0") for lit in clause.split("&")]
        clauses.append("(" + " & ".join(lits) + ")")
    return "(" + " | ".join(clauses) + ")"


def machine_to_ltl(rm: RewardMachine, fall_off_pays: bool = False) -> str:
    """An LTL formula with the machine's language, derived edge by edge.

    For a machine whose edges other than self-loops form no cycle (every published
    task): the formula of state ``u`` is ``L_u U (C_1 & X phi(v_1) | ... )`` where
    ``L_u`` is the condition of ``u``'s self-loop and ``C_i`` that of its edge to
    ``v_i``, each restricted to the letters for which it is the first edge in file
    order that holds (so simultaneous propositions go where the machine sends them);
    an edge into a terminal state is ``C_i`` alone when it pays, absent otherwise.
    With ``fall_off_pays`` (the published code's reward, :meth:`RewardMachine.fall_off_reward`)
    a state whose fall-off pays also exits on the letters no edge matches.

    Raises:
        ValueError: The machine has a cycle through two or more states.

    """
    memo: dict[int, str] = {}
    visiting: set[int] = set()

    def phi(u: int) -> str:
        if u in memo:
            return memo[u]
        if u in visiting:
            raise ValueError(f"reward machine: a cycle through state {u}; no formula is derived")
        visiting.add(u)
        earlier: list[str] = []
        loop, exits = "0", []
        for e in [e for e in rm.edges if e.src == u]:
            cond = _spot_condition(e.formula)
            first = cond if not earlier else f"({cond} & !({' | '.join(earlier)}))"
            earlier.append(cond)
            if e.dst == u:
                loop = first
            elif e.dst in rm.terminal:
                if e.reward > 0:
                    exits.append(first)
            else:
                exits.append(f"({first} & X({phi(e.dst)}))")
        if fall_off_pays and rm.fall_off_reward(u) > 0 and earlier:
            exits.append(f"!({' | '.join(earlier)})")
        visiting.discard(u)
        memo[u] = f"({loop}) U ({' | '.join(exits) or '0'})"
        return memo[u]

    return phi(rm.initial)


def holds(formula: str, letter: frozenset[str]) -> bool:
    """Whether a published edge formula holds for the set of true propositions."""
    for clause in formula.split("|"):
        if all(_literal(lit.strip(), letter) for lit in clause.split("&")):
            return True
    return False


def _literal(lit: str, letter: frozenset[str]) -> bool:
    if lit.startswith("!"):
        return not _literal(lit[1:].strip(), letter)
    if lit == "True":
        return True
    if lit == "False":
        return False
    return lit in letter


def _check_formula(formula: str, line: int) -> None:
    for clause in formula.split("|"):
        for lit in clause.split("&"):
            if not _LITERAL.match(lit.strip().replace("! ", "!")):
                raise ConfigError(f"reward machine line {line}: {lit.strip()!r} is not a literal of {formula!r}")


def _rename(formula: str, rename: Mapping[str, str]) -> str:
    if not rename:
        return formula
    return re.sub(r"[A-Za-z_][A-Za-z0-9_]*", lambda m: rename.get(m[0], m[0]), formula)
