"""Deep planning (``agent.planning_sweeps`` with ``agent.kind: dqn``): value iteration on
the learned transition network, checked against a dense value iteration of the product
written here from the model's transition arrays, by hand on a line, and through training
(the network fits the plan; resume; off is unchanged; bad settings are one-line errors).
"""

from __future__ import annotations

import numpy as np
import pytest

from deepqsq.config import load_config
from deepqsq.deep.plan import ModelPlan
from deepqsq.product.kernels import product_tables
from deepqsq.training.run import prepare, train

GRID = [
    "env.id=deepqsq/LargeSlipperyGrid-v0",
    "env.kwargs={size: 8, seed: 1, dynamics: sideways, p: 0.85, random_start: true}",
    "task.formula=GF goal1 & GF goal2 & G !unsafe",
    "task.r_F=0.9",
    "task.gamma_F=0.99",
    "agent.kind=dqn",
    "dqn.n_envs=4",
    "dqn.hidden=[64, 64]",
    "dqn.learning_starts=100",
    "train.runs=1",
    "train.plots=false",
]


def _run(overrides=()):
    prep = prepare(load_config(None, [*GRID, "agent.planning_sweeps=5", *overrides]))
    return prep, prep.runner.state[0]


def _true_probs(model, env) -> np.ndarray:
    """``P(d | s, a)`` of the model itself, as the displacement classes of its transitions."""
    probs = np.zeros((model.n_states, model.n_actions, env.neighbour.shape[1]))
    d = env.displacement_class(model.src, model.dst)
    np.add.at(probs, (model.src, model.act, d), model.prob)
    return probs


def _dense_value_iteration(model, task, iterations: int) -> np.ndarray:
    """Q* of the product, ``(S, E, U)``, by dense Jacobi value iteration (Eq. 11-12)."""
    auto = task.automaton
    letters = model.letters(task.ldgba.aps)
    P = np.zeros((model.n_states, model.n_actions, model.n_states))
    np.add.at(P, (model.src, model.act, model.dst), model.prob)
    n_e, n_eps, n_env = auto.n_states, auto.n_eps, model.n_actions
    e1 = auto.next[:, letters]  # (E, S'): the automaton state after entering s'
    R = task.reward_table[:, letters]  # (E, S')
    G = task.discount_table[:, letters]
    avail = model.available
    q = np.zeros((model.n_states, n_e, n_env + n_eps))
    for _ in range(iterations):
        mask = np.concatenate(
            [
                np.broadcast_to(avail[:, None, :], (model.n_states, n_e, n_env)),
                np.broadcast_to(auto.eps_available[None], (model.n_states, n_e, n_eps)),
            ],
            axis=2,
        )
        v = np.where(mask, q, -np.inf).max(axis=2)
        v = np.where(np.isfinite(v), v, 0.0)  # (S, E)
        v_next = v[np.arange(model.n_states)[None, :], e1]  # (E, S'): V(s', delta(e, L(s')))
        env_q = np.einsum("sat,et->sea", P, R + G * v_next)
        eps_q = np.zeros((model.n_states, n_e, n_eps))
        for k in range(n_eps):
            ok = auto.eps_next[:, k] >= 0
            eps_q[:, ok, k] = task.gamma_F * v[:, auto.eps_next[ok, k]]
        new = np.concatenate([env_q, eps_q], axis=2)
        new[:, auto.sink] = 0.0
        q = np.where(mask, new, 0.0)
    return q


def test_the_plan_on_the_true_model_is_the_products_value_iteration():
    prep, run = _run()
    env, task = run.env, prep.task
    plan = ModelPlan(env, product_tables(env.model, task), run.product.n_actions, sweeps=3000)
    plan.see(np.arange(env.table.shape[0]))
    plan.replan(_true_probs(env.model, env))
    expected = _dense_value_iteration(env.model, task, 3000)
    mask = np.concatenate(
        [
            np.broadcast_to(env.model.available[:, None, :], (*expected.shape[:2], env.n_actions)),
            np.broadcast_to(task.automaton.eps_available[None], (*expected.shape[:2], task.automaton.n_eps)),
        ],
        axis=2,
    )
    assert expected[mask].max() > 0.3  # the task is reachable: not a table of zeros
    assert np.abs(plan.q[mask] - expected[mask]).max() < 1e-9


def test_the_plan_by_hand_on_a_line():
    """S a b on a line, deterministic moves to the right: from "nothing seen", S -> a is
    accepting (a new set: 0.1) and then a -> b completes the round (0.1 after the
    discount r_F = 0.9): 0.1 + 0.9 * 0.1. Cells never entered are worth nothing: with b
    unknown, a -> b is worth 0."""
    overrides = [
        "env.id=deepqsq/GridWorld-v0",
        "env.kwargs={layout: ['S a b c']}",
        "task.formula=GF a & GF b & G !c",
        "safety.enabled=true",
    ]
    prep = prepare(load_config(None, [*GRID, "agent.planning_sweeps=5", *overrides]))
    run = prep.runner.state[0]
    env, task = run.env, prep.task
    right = 3  # GridWorld: up, down, left, right
    cells = {next(iter(lab)) if lab else "S": s for s, lab in enumerate(env.model.labels)}
    probs = np.zeros((env.table.shape[0], env.n_actions, 5))
    probs[:, :, 0] = 1.0  # stay, except moving right
    probs[:, right, 0], probs[:, right, 4] = 0.0, 1.0
    plan = ModelPlan(env, product_tables(env.model, task), run.product.n_actions, sweeps=4)
    auto, letter = task.automaton, task.ldgba.letter
    e0 = int(auto.next[auto.initial, letter(())])
    plan.see(np.array([cells["S"], cells["a"]]))
    plan.replan(probs)
    e_a = int(auto.next[e0, letter(("a",))])
    assert plan.q[cells["a"], e_a, right] == 0.0  # b not yet entered
    assert plan.q[cells["S"], e0, right] == pytest.approx(0.1, abs=1e-12)
    plan.see(np.array([cells["b"]]))
    plan.replan(probs)
    assert plan.q[cells["a"], e_a, right] == pytest.approx(0.1, abs=1e-12)
    assert plan.q[cells["S"], e0, right] == pytest.approx(0.1 + 0.9 * 0.1, abs=1e-12)
    assert not plan.q[cells["c"]].any()  # never entered, never planned


TINY = ["train.episodes=6", "train.steps_per_episode=100", "explore.decay_episodes=3"]


def test_the_network_fits_the_plan(tmp_path):
    """Trained with planning, the network's Q is close to the plan's on the entered
    cells (much closer than the same network trained without it)."""
    prep = prepare(load_config(None, [*GRID, *TINY, "agent.planning_sweeps=50", "dqn.gradient_steps=4"]))
    train(prep, tmp_path / "plan", progress=False)
    runner = prep.runner
    run = runner.state[0]
    plan = run.plan
    assert plan.ready and plan.known.sum() > 20 and plan.q.max() > 0.05
    s = np.flatnonzero(plan.known)
    live = plan.live_e
    ss, ee = np.repeat(s, len(live)), np.tile(live, len(s))
    q_net = runner.q_values(0, ss, ee)
    mask = np.concatenate([run.env.model.available[ss], prep.task.automaton.eps_available[ee]], axis=1)
    err = np.abs(q_net - plan.q[ss, ee])[mask].mean()
    scale = np.abs(plan.q[ss, ee])[mask].mean()
    assert err < 0.25 * scale, (err, scale)


def test_planning_changes_training_and_off_is_unchanged(tmp_path):
    def rows(name, extra):
        prep = prepare(load_config(None, [*GRID, *TINY, *extra]))
        train(prep, tmp_path / name, progress=False)
        return (tmp_path / name / "metrics.csv").read_text()

    base = rows("base", [])
    assert rows("off", ["agent.planning_sweeps=0"]) == base
    assert rows("on", ["agent.planning_sweeps=3"]) != base


def test_the_checkpoint_holds_the_plan(tmp_path):
    from deepqsq.training.trainer import Trainer

    prep = prepare(load_config(None, [*GRID, *TINY, "agent.planning_sweeps=3"]))
    train(prep, tmp_path / "run", progress=False)
    fresh = prepare(load_config(None, [*GRID, *TINY, "agent.planning_sweeps=3"])).runner
    fresh.load_state_dict(Trainer.read_checkpoint(tmp_path / "run")["runner"])
    a, b = fresh.state[0].plan, prep.runner.state[0].plan
    assert a.ready and np.array_equal(a.q, b.q) and np.array_equal(a.known, b.known)


@pytest.mark.parametrize(
    "extra",
    [
        ["safety.enabled=false"],
        ["env.id=deepqsq/ContinuousNav-v0", "env.kwargs={}", "task.formula=GF goal1 & GF goal2 & G !unsafe"],
    ],
    ids=["no-safety-networks", "continuous"],
)
def test_deep_planning_needs_a_learned_grid_model(tmp_path, capsys, extra):
    from deepqsq.cli import main

    argv = [f"--set={o}" for o in [*GRID, "agent.planning_sweeps=2", *extra]]
    code = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "agent.planning_sweeps = 2: deep planning" in err, err
    assert not (tmp_path / "o").exists()
