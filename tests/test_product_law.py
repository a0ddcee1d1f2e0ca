"""Every implementation of the product's step law against the explicit product.

The law (Definition 4, Eq. 11-15, docs/paper.md R3, R4, R12) is implemented by the
compiled kernel (tabular learner on exact models), the batched array version
(``deepqsq.product.law``, used by the deep learner's ``VectorProduct`` over any
environment and by the gymnasium wrapper ``ProductEnv``) and the explicit product of
the exact evaluator. For random formulas (``spot.randltl``) on random explicit MDPs,
every product state, every product action and every successor of the model are
stepped in each backend, with the uniform that selects that successor; successor,
probability, reward, discount and flags must equal the explicit product's.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
import spot
from conftest import random_mdp

from deepqsq.exact import build_product
from deepqsq.product import ProductEnv, Task
from deepqsq.product.batch_env import ModelBatchEnv
from deepqsq.product.kernels import product_tables, step_batch
from deepqsq.product.vector import VectorProduct
from envs.model_env import ModelEnv

APS = ["a", "b", "c"]


class Uniforms:
    """A stand-in random generator that returns the given uniform."""

    def __init__(self, u: float = 0.5):
        self.u = u

    def random(self, size=None, out=None):
        if size is None:
            return self.u
        return np.full(size, self.u)


def successors(model, s, a):
    """``[(s', probability, uniform that selects it)]`` in the model's sampling order."""
    nxt, cum = model._padded
    out, lo = [], 0.0
    for k in range(nxt.shape[2]):
        hi = cum[s, a, k]
        top = 1.0 if np.isinf(hi) else hi
        if top > lo:
            out.append((int(nxt[s, a, k]), top - lo, (lo + top) / 2))
        if np.isinf(hi):
            break
        lo = hi
    return out


def exact_law(p, x, action):
    """The explicit product's transitions of ``x`` under ``action``: ``{(dst, acc, round): prob}``
    (None if the action is not available there)."""
    for c in range(p.choice_ptr[x], p.choice_ptr[x + 1]):
        if p.choice_action[c] == action:
            out = defaultdict(float)
            for t in range(p.tr_ptr[c], p.tr_ptr[c + 1]):
                out[(int(p.tr_dst[t]), bool(p.tr_acc[t]), bool(p.tr_round[t]))] += float(p.tr_prob[t])
            return dict(out)
    return None


class Backends:
    """The three stepping backends, each set to a product state and stepped once."""

    def __init__(self, model, task):
        self.model, self.task = model, task
        self.tables = product_tables(model, task)
        self.vector = VectorProduct(
            ModelBatchEnv(model, task.ldgba.aps, task.unsafe, 1, np.eye(model.n_states, dtype=np.float32)), task
        )
        self.wrapper = ProductEnv(ModelEnv(model), task)
        self.wrapper.reset(seed=0)

    def kernel(self, s, e, a, u):
        st, ee = np.array([s]), np.array([e])
        f, b = np.zeros((1, 2)), np.zeros((1, 4), dtype=np.bool_)
        tphi = np.zeros((1, self.task.automaton.n_states), dtype=np.bool_)
        step_batch(self.tables, st, ee, np.array([a]), np.array([u]), tphi, f, b)
        terminal = bool(self.tables.terminal[ee[0]])
        moved = bool(b[0, 3]) and not bool(b[0, 2])
        return (
            int(st[0]),
            int(ee[0]),
            f[0, 0],
            f[0, 1],
            bool(b[0, 0]),
            bool(b[0, 1]),
            bool(b[0, 3]),
            (moved and terminal),
        )

    def batched(self, s, e, a, u):
        v = self.vector
        v.env.state[0] = s
        v.e[0] = e
        out = v.step(np.array([a]), np.array([True]), Uniforms(u))
        return (
            int(v.env.state[0]),
            int(v.e[0]),
            out.reward[0],
            out.discount[0],
            bool(out.accepting[0]),
            bool(out.round_completed[0]),
            bool(out.valid[0]),
            bool(out.terminated[0]),
        )

    def gym(self, s, e, a, u):
        w = self.wrapper
        env = w.env.unwrapped
        env.state = s
        w._env_info = env.state_info(s)
        w._last_labels = env.state_info(s)["labels"]
        w._e = e
        env._np_random = Uniforms(u)
        _, reward, terminated, _, info = w.step(a)
        return (
            int(env.state),
            int(w.eldgba_state),
            reward,
            info["discount"],
            info["accepting"],
            info["round_completed"],
            info["action_valid"],
            terminated,
        )


def check_pair(model, task, seen):
    p = build_product(model, task)
    auto = task.automaton
    back = Backends(model, task)
    n_env = model.n_actions
    checked = 0
    for x in np.flatnonzero(~p.collapsed):
        s, e = int(p.env_state[x]), int(p.eldgba[x])
        for a in range(n_env + auto.n_eps):
            law = exact_law(p, x, a)
            if a < n_env and model.available[s, a]:
                moves = successors(model, s, a)
            else:
                moves = [(s, 1.0, 0.5)]
            for name, step in (("kernel", back.kernel), ("batched", back.batched), ("gym", back.gym)):
                got = defaultdict(float)
                for s1_model, prob, u in moves:
                    s1, e1, reward, discount, acc, rnd, valid, term = step(s, e, a, u)
                    assert s1 == s1_model, (name, s, e, a)
                    if law is None:  # unavailable: a no-op
                        seen["no-op"] += 1
                        assert (s1, e1, valid, reward, acc) == (s, e, False, 0.0, False), (name, s, e, a)
                        assert discount == task.gamma_F and not term, (name, s, e, a)
                        continue
                    assert valid, (name, s, e, a)
                    is_env = a < n_env
                    completes = is_env and task.on_accept == "terminate" and task.done[e1] and not task.done[e]
                    paid = acc or completes  # a completing step is paid like an accepting one
                    assert reward == ((1 - task.r_F) if paid else 0.0), (name, s, e, a)
                    assert discount == (task.r_F if paid else task.gamma_F), (name, s, e, a)
                    ends = task.terminate_on_sink and bool(auto.sink[e1])
                    ends = ends or (task.on_accept == "terminate" and bool(task.done[e1]))
                    assert term == (is_env and ends), (name, s, e, a)
                    got[(p.index(s1, e1), acc, rnd)] += prob
                    checked += 1
                    seen["epsilon"] += a >= n_env
                    seen["accepting"] += acc
                    seen["round"] += rnd
                    seen["terminated"] += term
                    seen["done"] += term and bool(task.done[e1])
                    seen["violation"] += bool(auto.violation[e1])
                if law is not None:
                    assert got.keys() == law.keys(), (name, s, e, a, dict(got), law)
                    for k, v in law.items():
                        assert got[k] == pytest.approx(v, abs=1e-12), (name, s, e, a, k)
    return checked


@pytest.mark.filterwarnings("ignore:the environment never produces")
def test_every_backend_follows_the_explicit_product_on_random_pairs():
    rng = np.random.default_rng(7)
    gen = spot.randltl(APS, seed=11, tree_size=(5, 16), simplify=3)
    pairs, steps = 0, 0
    seen = defaultdict(int)
    while pairs < 220:
        formula = str(next(gen))
        task = Task(formula, on_violation=["continue", "terminate"][pairs % 2])
        if pairs % 3 == 0 and task.done.any():  # co-safe: end episodes when the task is done
            task = Task(formula, on_violation=task.on_violation, on_accept="terminate")
        model = random_mdp(rng, int(rng.integers(2, 7)), APS, n_actions=int(rng.integers(1, 4)))
        if task.automaton.n_states > 40:
            continue
        steps += check_pair(model, task, seen)
        pairs += 1
    assert steps > 10_000
    # The draw exercises every part of the law.
    parts = ("epsilon", "accepting", "round", "terminated", "violation", "no-op", "done")
    assert min(seen[k] for k in parts) >= 50, seen


@pytest.mark.filterwarnings("ignore:the environment never produces")
def test_backends_agree_with_shaping_along_random_walks():
    """Shaping (Eq. 13-15) depends on ``T_Phi``, which the explicit product does not
    hold: the three backends are run side by side with the same actions and uniforms."""
    rng = np.random.default_rng(3)
    gen = spot.randltl(APS, seed=5, tree_size=(6, 16), simplify=3)
    walks = 0
    while walks < 60:
        task = Task(str(next(gen)), shaping=True)
        if task.automaton.n_states > 40:
            continue
        model = random_mdp(rng, int(rng.integers(2, 7)), APS, n_actions=2)
        back = Backends(model, task)
        n_u = model.n_actions + task.automaton.n_eps
        s0 = 0
        e0 = int(task.automaton.next[task.automaton.initial, model.letters(task.ldgba.aps)[s0]])
        tphi_k = np.array([task.shaping_initial.copy()])
        tphi_k[0, e0] = False
        back.vector.env.state[0], back.vector.e[0] = s0, e0
        back.vector.tphi[0] = tphi_k[0]
        back.wrapper.reset(seed=0, options={"state": s0})
        states = [(s0, e0)] * 3
        for _ in range(30):
            a, u = int(rng.integers(0, n_u)), float(rng.random())
            s, e = states[0]
            st, ee = np.array([s]), np.array([e])
            f, b = np.zeros((1, 2)), np.zeros((1, 4), dtype=np.bool_)
            step_batch(back.tables, st, ee, np.array([a]), np.array([u]), tphi_k, f, b)
            out = back.vector.step(np.array([a]), np.array([True]), Uniforms(u))
            env = back.wrapper.env.unwrapped
            env._np_random = Uniforms(u)
            _, reward, _, _, info = back.wrapper.step(a)
            assert f[0, 0] == out.reward[0] == reward
            assert int(ee[0]) == int(back.vector.e[0]) == back.wrapper.eldgba_state
            assert int(st[0]) == int(back.vector.env.state[0]) == env.state
            assert (tphi_k[0] == back.vector.tphi[0]).all() and (back.wrapper._tphi[0] == tphi_k[0]).all()
            states = [(int(st[0]), int(ee[0]))] * 3
        walks += 1
