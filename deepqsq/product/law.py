"""The step law of the product (Definition 4, Eq. 11-15) on arrays of runs.

One product step of a run in E-LDGBA state ``e`` is one of:

* an **environment action** that the environment carried out: the environment
  entered a state with letter ``L(s')``, the automaton moves to
  ``e' = delta(e, L(s'))`` (the label of the state *entered*, docs/paper.md R12), the
  step earns ``1 - r_F`` and discounts by ``r_F`` when it removed an accepting set
  from the frontier (Eq. 11-12, R3), else 0 and ``gamma_F``; with shaping
  (Eq. 13-15, R4) a non-accepting step into a state of ``T_Phi`` earns
  ``gamma_F (1 - r_F)`` more and removes it from ``T_Phi``, and a completed round
  resets ``T_Phi``; entering a rejecting sink ends the episode under
  ``on_violation: terminate``, entering a state where the task is done under
  ``on_accept: terminate``;
* an **ε-action** ``k``: the automaton jumps to ``eps_next[e, k]`` if that exists (the
  environment does not move, nothing is earned, the discount is ``gamma_F``), else a
  no-op;
* an **unavailable environment action**: a no-op (nothing moves, nothing earned).

:func:`automaton_step` is this law for a batch of runs with numpy; the batched product
of any environment (:class:`~deepqsq.product.vector.VectorProduct`) and the
gymnasium wrapper (:class:`~deepqsq.product.env.ProductEnv`, the one-run case) use it.
The compiled kernel (:func:`deepqsq.product.kernels.step_run`, the tabular speed path
on exact models) and the explicit product of the exact evaluator
(:func:`deepqsq.exact.product.build_product`) implement the same law on their own
data layout; ``tests/test_product_law.py`` checks all four against each other on
random formulas and models.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepqsq.product.task import Task


@dataclass
class LawStep:
    """The automaton side of one step of every run (arrays of shape ``(n,)``).

    Attributes:
        eldgba: E-LDGBA state after the step.
        reward: Eq. 11 (plus Eq. 13 shaping when enabled).
        discount: Eq. 12 (``gamma_F`` for ε-moves and no-ops).
        accepting: The step removed an accepting set from the frontier.
        round_completed: The step completed a round (``B``).
        epsilon: The action was an ε-action.
        valid: Something moved (an environment step was taken, or an available ε-jump).
        terminated: The step entered a terminal state (:attr:`Task.terminal`: a rejecting
            sink under ``on_violation: terminate``, a done state under ``on_accept: terminate``).

    """

    eldgba: np.ndarray
    reward: np.ndarray
    discount: np.ndarray
    accepting: np.ndarray
    round_completed: np.ndarray
    epsilon: np.ndarray
    valid: np.ndarray
    terminated: np.ndarray


def start(task: Task, letters: np.ndarray, tphi: np.ndarray | None = None, rows: np.ndarray | None = None):
    """E-LDGBA states of runs that start in states with ``letters``:
    ``delta((q0, F), L(s0))`` (the start's label is read, R12). With shaping, the
    runs' rows ``rows`` (default all) of ``tphi`` are reset to ``T_Phi0`` minus that state.
    """
    auto = task.automaton
    e = auto.next[auto.initial, np.asarray(letters, dtype=np.int64)]
    if task.shaping and tphi is not None:
        rows = np.arange(len(e)) if rows is None else np.asarray(rows)
        tphi[rows] = task.shaping_initial
        tphi[rows, e] = False
    return e


def automaton_step(
    task: Task,
    eldgba: np.ndarray,
    letters: np.ndarray,
    moved: np.ndarray,
    eps_action: np.ndarray,
    tphi: np.ndarray | None = None,
) -> LawStep:
    """One product step of every run, the automaton side (module docstring).

    Args:
        task: The compiled task.
        eldgba: int ``(n,)``: E-LDGBA states before the step.
        letters: int ``(n,)``: letters of the states the environments are in after the
            step (read only where ``moved``).
        moved: bool ``(n,)``: an environment action was carried out.
        eps_action: int ``(n,)``: the ε-action index ``k`` where one was taken, -1 elsewhere.
        tphi: bool ``(n, E)``: the shaping frontiers, updated in place (when shaping).

    """
    auto = task.automaton
    e0 = np.asarray(eldgba, dtype=np.int64)
    moved = np.asarray(moved, dtype=bool)
    is_eps = np.asarray(eps_action) >= 0
    if auto.n_eps:
        target = np.where(is_eps, auto.eps_next[e0, np.maximum(eps_action, 0)], -1)
    else:
        target = np.full(len(e0), -1, dtype=np.int64)
    jumped = is_eps & (target >= 0)
    lt = np.where(moved, letters, 0)
    e1 = np.where(moved, auto.next[e0, lt], np.where(jumped, target, e0))
    accepting = moved & auto.accepting[e0, lt]
    completed = moved & auto.round[e0, lt]
    reward = np.where(moved, task.reward_table[e0, lt], 0.0)
    discount = np.where(moved, task.discount_table[e0, lt], task.gamma_F)
    if task.shaping and tphi is not None:
        rows = np.arange(len(e0))
        reward = reward + np.where(moved, task.shaping_bonus(accepting, tphi[rows, e1]), 0.0)
        tphi[completed] = task.shaping_initial
        visit = moved & ~accepting & ~completed
        tphi[rows[visit], e1[visit]] = False
    return LawStep(
        eldgba=e1,
        reward=reward,
        discount=discount,
        accepting=accepting,
        round_completed=completed,
        epsilon=is_eps,
        valid=moved | jumped,
        terminated=moved & task.terminal[e1],
    )
