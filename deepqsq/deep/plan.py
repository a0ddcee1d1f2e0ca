"""Planning on the learned transition network (``agent.planning_sweeps`` in deep mode).

The learned safety values (Eq. 22-23) already train a transition network
``P̄(d | s, a)`` over the five grid displacements, and the automaton is known. Before
each episode, :meth:`ModelPlan.replan` tabulates ``P̄`` for every cell and runs
``agent.planning_sweeps`` Gauss-Seidel sweeps of value iteration over the product on
it (the kernel the tabular learner plans with,
:func:`deepqsq.learners.planning.sweep_model`), warm-started from the previous plan::

    Q_plan((s, e), a) <- sum_d P̄(d | s, a) [R(e, L(s')) + gamma(e, L(s')) max_u' Q_plan((s', delta(e, L(s'))), u')]
    Q_plan((s, e), eps_k) <- gamma_F max_u' Q_plan((s, e_k), u')

with ``s'`` the cell one displacement ``d`` from ``s`` (Eq. 11-12 for reward and
discount). Only cells the run has entered are planned and bootstrapped from: their
labels are the ones observed there; an unknown cell is worth 0.

Once there is a plan, the run acts by (and is evaluated by) the planned values on the
cells it has entered and by the Q-network elsewhere
(:meth:`deepqsq.deep.run_state.DeepRun.scores`; the safety values still enter the
score, Eq. 25). The Q-network learns the plan beside its Double DQN loss: every update
adds the Huber loss between ``Q(x, .)`` and ``Q_plan(x, .)`` over the available actions
of a batch of product states ``x = (s, e)`` drawn uniformly from the entered cells and
the live E-LDGBA states (:meth:`ModelPlan.batch`), so that the two agree where they
meet. The plan moves values along the whole learned model at once where temporal
differences move them one step per update.
"""

from __future__ import annotations

import numpy as np
import torch

from deepqsq.learners.planning import sweep_model
from deepqsq.product.kernels import ProductTables


class ModelPlan:
    """One deep run's plan on its learned grid model.

    Args:
        env: The run's batched grid environment (``kind == "grid"``).
        tables: The product tables of the environment's model and the task.
        n_actions: Product actions ``U`` (environment actions and ε-actions).
        sweeps: Value-iteration sweeps per :meth:`replan`.

    """

    def __init__(self, env, tables: ProductTables, n_actions: int, sweeps: int) -> None:
        self.env = env
        self.tables = tables
        self.sweeps = int(sweeps)
        n_s, n_a = env.table.shape[0], env.n_actions
        n_e = tables.next.shape[0]
        self.q = np.zeros((n_s, n_e, n_actions))
        self.known = np.zeros(n_s, dtype=np.bool_)
        self.succ = np.ascontiguousarray(np.broadcast_to(env.neighbour[:, None, :], (n_s, n_a, env.neighbour.shape[1])))
        self.live_e = np.flatnonzero(~tables.sink & ~tables.terminal)
        self.ready = False

    def see(self, states: np.ndarray) -> None:
        """Mark the cells entered (their labels are known from now on)."""
        self.known[states] = True

    def replan(self, probs: np.ndarray) -> None:
        """``sweeps`` sweeps of value iteration on the model ``probs``.

        Args:
            probs: float ``(S, A, 5)``: ``P̄(d | s, a)`` of every cell (the transition
                network now), displacements in the order of ``env.neighbour``.

        """
        norm = np.repeat(self.known[:, None].astype(np.float64), self.env.n_actions, axis=1)
        sweep_model(self.q, self.succ, np.asarray(probs, dtype=np.float64), norm, self.known, self.tables, self.sweeps)
        self.ready = True

    def batch(self, n: int, rng: np.random.Generator, product, device) -> tuple[torch.Tensor, ...]:
        """``(obs (n, d), target (n, U), mask (n, U))``: planned values of ``n`` product
        states drawn uniformly from the entered cells and the live E-LDGBA states.
        """
        cells = np.flatnonzero(self.known)
        s = cells[rng.integers(0, len(cells), size=n)]
        e = self.live_e[rng.integers(0, len(self.live_e), size=n)]
        obs = product.observe(e, self.env.table[s])
        mask = product.task.action_mask(self.env.model.available[s], e)
        return (
            torch.as_tensor(obs, device=device),
            torch.as_tensor(self.q[s, e], dtype=torch.float32, device=device),
            torch.as_tensor(mask, device=device),
        )

    def state_dict(self) -> dict:
        return {"q": self.q.copy(), "known": self.known.copy(), "ready": self.ready}

    def load_state_dict(self, d: dict) -> None:
        self.q[...] = d["q"]
        self.known[...] = d["known"]
        self.ready = d["ready"]
