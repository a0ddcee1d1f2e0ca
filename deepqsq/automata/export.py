"""Writing automata back out: Spot objects (for checks), HOA and Graphviz.

Spot has no ε-transitions, so an ε-move ``q -ε-> t`` is *folded* into the letter that
follows it: ``q`` gets an edge ``q -σ-> delta(t, σ)`` for every letter ``σ``. The result
is an equivalent ε-free (nondeterministic) automaton that Spot can read and compare.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from deepqsq.automata.eldgba import ELDGBA
from deepqsq.automata.ldgba import LDGBA
from deepqsq.automata.spot_adapter import letter_cubes, letters_to_formula_text


def _edges_by_pair(rows: list[tuple[int, int, int, tuple[int, ...]]]) -> dict[tuple, list[int]]:
    """Group ``(src, letter, dst, marks)`` into ``(src, dst, marks) -> letters``."""
    grouped: dict[tuple, list[int]] = defaultdict(list)
    for src, letter, dst, marks in rows:
        grouped[(src, dst, marks)].append(letter)
    return grouped


def _to_twa(n: int, initial: int, aps: tuple[str, ...], n_sets: int, rows, name: str) -> Any:
    import buddy
    import spot

    d = spot.make_bdd_dict()
    aut = spot.make_twa_graph(d)
    for p in aps:
        aut.register_ap(p)
    aut.set_generalized_buchi(n_sets)
    aut.new_states(n)
    aut.set_init_state(initial)
    cubes = letter_cubes(aut, aps)
    for (src, dst, marks), letters in sorted(_edges_by_pair(rows).items()):
        cond = buddy.bddfalse
        for letter in letters:
            cond = buddy.bdd_or(cond, cubes[letter])
        aut.new_edge(src, dst, cond, list(marks))
    aut.set_name(name)
    aut.merge_edges()
    return aut


def ldgba_to_spot(ldgba: LDGBA, keep_sinks: bool = True) -> Any:
    """The LDGBA as an ε-free Spot automaton with state-based generalized Büchi marks.

    Each state's outgoing edges carry the marks of the sets the state belongs to, so
    a run visits ``F_j`` infinitely often iff it takes mark ``j`` infinitely often.
    ε-moves are folded into the following letter.

    Args:
        ldgba: The automaton.
        keep_sinks: Keep the sinks' self-loops (omitting them gives the same language).

    """
    membership = [tuple(int(j) for j in np.flatnonzero(ldgba.accepting_sets[:, q])) for q in range(ldgba.n_states)]
    rows = []
    for q in range(ldgba.n_states):
        if ldgba.sink[q] and not keep_sinks:
            continue
        targets = [q] + [int(t) for t in ldgba.eps[q] if t >= 0]
        for letter in range(ldgba.n_letters):
            for t in targets:
                dst = int(ldgba.delta[t, letter])
                if ldgba.sink[dst] and not keep_sinks:
                    continue
                rows.append((q, letter, dst, membership[q]))
    return _to_twa(ldgba.n_states, ldgba.initial, ldgba.aps, ldgba.n_sets, rows, ldgba.formula)


def eldgba_to_spot(e: ELDGBA) -> Any:
    """The E-LDGBA as an ε-free Büchi automaton: mark 0 on accepting transitions."""
    rows = []
    for s in range(e.n_states):
        for letter in range(e.ldgba.n_letters):
            rows.append((s, letter, int(e.next[s, letter]), (0,) if e.accepting[s, letter] else ()))
            for t in e.eps_next[s]:
                if t >= 0:
                    rows.append((s, letter, int(e.next[t, letter]), (0,) if e.accepting[t, letter] else ()))
    return _to_twa(e.n_states, e.initial, e.ldgba.aps, 1, rows, f"E-LDGBA of {e.ldgba.formula}")


def to_hoa(ldgba: LDGBA) -> str:
    """HOA text of the ε-folded LDGBA (see :func:`ldgba_to_spot`)."""
    return ldgba_to_spot(ldgba).to_str("hoa")


def _dot_escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def to_dot(ldgba: LDGBA) -> str:
    """Graphviz text of the LDGBA: ``Q_N`` and ``Q_D`` as clusters, ε-moves dashed,
    accepting-set membership in the state labels, one edge per successor with its
    letters written as a propositional formula.
    """
    lines = [
        "digraph LDGBA {",
        "  rankdir=LR;",
        f'  label="{_dot_escape(ldgba.formula)}";',
        '  node [shape=circle, fontname="Helvetica"];',
        "  __init [shape=point];",
    ]
    for cluster, members in (
        ("Q_N", np.flatnonzero(~ldgba.deterministic)),
        ("Q_D", np.flatnonzero(ldgba.deterministic)),
    ):
        if len(members) == 0:
            continue
        lines.append(f'  subgraph cluster_{cluster} {{ label="{cluster}"; style=dashed;')
        for q in members:
            sets = [f"F{j + 1}" for j in np.flatnonzero(ldgba.accepting_sets[:, q])]
            label = ldgba.state_names[q] + (f"\\n{{{','.join(sets)}}}" if sets else "")
            shape = "doublecircle" if sets else ("box" if ldgba.sink[q] else "circle")
            lines.append(f'    q{q} [label="{_dot_escape(label)}", shape={shape}];')
        lines.append("  }")
    lines.append(f"  __init -> q{ldgba.initial};")
    for q in range(ldgba.n_states):
        for dst in np.unique(ldgba.delta[q]):
            letters = ldgba.delta[q] == dst
            lines.append(f'  q{q} -> q{dst} [label="{_dot_escape(letters_to_formula_text(letters, ldgba.aps))}"];')
        for k, t in enumerate(ldgba.eps[q]):
            if t >= 0:
                lines.append(f'  q{q} -> q{t} [label="ε{k}", style=dashed];')
    lines.append("}")
    return "\n".join(lines) + "\n"
