"""Deep exploration. Planning (``agent.planning_sweeps`` with ``agent.kind: dqn``): value
iteration on the learned transition network, checked against a dense value iteration of
the product written here from the model's transition arrays, by hand on a line, and
through training (the network fits the plan; resume; off is unchanged; bad settings are
one-line errors). Observed safety statuses (``safety.observed``): the tables on entered cells, off is
unchanged, resume, bad settings. Novelty (``bonus.kind: rnd``): random network distillation by hand,
its bonus decays with training on a state, the intrinsic batch, and the same training
checks.
"""

from __future__ import annotations

import csv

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


def test_with_a_plan_the_run_acts_by_it_on_entered_cells(tmp_path):
    """The values the run acts and is evaluated by: the plan's on entered cells, the
    network's on the others (and the network's alone before the first plan)."""
    prep = prepare(load_config(None, [*GRID, *TINY, "agent.planning_sweeps=3"]))
    runner = prep.runner
    run = runner.state[0]
    n_s = run.env.table.shape[0]
    s = np.arange(n_s)
    e = np.full(n_s, int(run.plan.live_e[0]))
    obs = run.product.observe(e, run.env.table[s])
    assert np.array_equal(runner.q_values(0, s, e), run.q(obs))  # no plan yet
    train(prep, tmp_path / "run", progress=False)
    run.plan.known[: n_s // 2] = False
    got = runner.q_values(0, s, e)
    known = run.plan.known[s]
    assert known.any() and (~known).any()
    assert np.array_equal(got[known], run.plan.q[s[known], e[known]])
    assert np.array_equal(got[~known], run.q(obs)[~known].astype(np.float64))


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


# ----------------------------------------------------------------- novelty (RND)
NAV = [
    "env.id=deepqsq/ContinuousNav-v0",
    "env.kwargs={start: null}",
    "task.formula=GF goal1 & GF goal2 & G !unsafe",
    "agent.kind=dqn",
    "dqn.n_envs=4",
    "dqn.hidden=[32, 32]",
    "dqn.learning_starts=50",
    "train.runs=1",
    "train.plots=false",
    "train.eval_episodes=4",
]


def test_rnd_reward_by_hand():
    """With zero predictor and a target whose last layer is known, the error is the
    squared norm of the target's output; before two batches the scale is 1, after them
    the running standard deviation of every error seen."""
    import torch

    from deepqsq.deep.novelty import EMBEDDING, RND

    rnd = RND(3, [4], 1e-3, None, torch.device("cpu"), seed=0)
    with torch.no_grad():
        for p in rnd.predictor.parameters():
            p.zero_()
        last = rnd.target.net[-1]
        last.weight.zero_()
        last.bias.copy_(torch.arange(EMBEDDING, dtype=torch.float32) / EMBEDDING)
    x = torch.rand(5, 3)
    expected = float((torch.arange(EMBEDDING, dtype=torch.float64) / EMBEDDING).pow(2).sum())
    assert rnd.reward(x).tolist() == pytest.approx([expected] * 5, rel=1e-6)
    seen = []
    for batch in (torch.rand(7, 3), torch.rand(9, 3)):
        seen += rnd.error(batch).tolist()
        rnd.update(batch)
    std = float(np.std(seen, ddof=1))
    assert rnd.count == 16 and rnd.mean == pytest.approx(np.mean(seen), rel=1e-6)
    assert rnd.reward(x).tolist() == pytest.approx((rnd.error(x).detach() / std).tolist(), rel=1e-5)


def test_the_rnd_bonus_decays_on_a_state_it_trains_on():
    import torch

    from deepqsq.deep.novelty import RND

    rnd = RND(2, [64, 64], 1e-3, None, torch.device("cpu"), seed=0)
    seen = torch.tensor([[0.2, 0.3]]).repeat(64, 1)
    novel = torch.tensor([[0.9, 0.8]])
    first = float(rnd.error(seen[:1]).detach())
    for _ in range(300):
        rnd.update(seen)
    trained, other = float(rnd.error(seen[:1]).detach()), float(rnd.error(novel).detach())
    assert trained < 0.01 * first
    assert other > 10 * trained  # a state it was not trained on keeps a much larger bonus


def test_the_intrinsic_batch():
    """Reward scale * r_int(x'), discount bonus.gamma, never terminal; under the env
    key ε-moves earn nothing; everything else as replayed."""
    import torch

    from deepqsq.deep.novelty import RND, intrinsic_batch
    from deepqsq.deep.replay import ReplayBuffer

    buf = ReplayBuffer(8, 3, 3)
    rng = np.random.default_rng(0)
    buf.add(
        obs=rng.random((4, 3)),
        action=np.array([0, 1, 2, 2]),
        reward=np.array([1.0, 0.0, 0.0, 0.5]),
        discount=np.full(4, 0.9),
        next_obs=rng.random((4, 3)),
        next_mask=np.ones((4, 3), dtype=bool),
        terminal=np.array([True, False, False, True]),
        env_move=np.ones(4, dtype=bool),
        displacement=np.zeros((4, 2)),
        disp_class=np.zeros(4, dtype=np.int64),
        safe_next=np.ones(4),
    )
    batch = buf.sample(6, rng, torch.device("cpu"))
    rnd = RND(3, [8], 1e-3, None, torch.device("cpu"), seed=0)
    out = intrinsic_batch(batch, rnd.reward(batch.next_obs), 0.5, 0.7)
    assert torch.allclose(out.reward, 0.5 * rnd.reward(batch.next_obs))
    assert (out.discount == torch.tensor(0.7)).all() and not out.terminal.any()
    assert torch.equal(out.obs, batch.obs) and torch.equal(out.action, batch.action)
    env_key = intrinsic_batch(batch, rnd.reward(batch.next_obs), 0.5, 0.7, eps_from=2)
    assert (env_key.reward[batch.action == 2] == 0).all()
    assert torch.allclose(env_key.reward[batch.action < 2], out.reward[batch.action < 2])


NAV_TINY = ["train.episodes=3", "train.steps_per_episode=40", "explore.decay_episodes=2"]


def _nav_rows(tmp_path, name, extra):
    prep = prepare(load_config(None, [*NAV, *NAV_TINY, *extra]))
    train(prep, tmp_path / name, progress=False)
    return prep, (tmp_path / name / "metrics.csv").read_text()


def test_rnd_changes_training_and_off_is_unchanged(tmp_path):
    _, base = _nav_rows(tmp_path, "base", [])
    assert _nav_rows(tmp_path, "off", ["bonus.kind=none", "bonus.scale=3.0", "bonus.key=env"])[1] == base
    prep, on = _nav_rows(tmp_path, "on", ["bonus.kind=rnd", "bonus.scale=1.0"])
    assert on != base
    run = prep.runner.state[0]
    assert run.novelty.count > 0 and run.q_int.updates == run.dqn.updates > 0


@pytest.mark.parametrize("key", ["product", "env"])
def test_the_checkpoint_holds_the_novelty_networks(tmp_path, key):
    import torch

    from deepqsq.training.trainer import Trainer

    extra = ["bonus.kind=rnd", f"bonus.key={key}"]
    prep, _ = _nav_rows(tmp_path, "run", extra)
    fresh = prepare(load_config(None, [*NAV, *NAV_TINY, *extra])).runner
    fresh.load_state_dict(Trainer.read_checkpoint(tmp_path / "run")["runner"])
    a, b = fresh.state[0], prep.runner.state[0]
    x = torch.rand(5, b.product.obs_dim)
    assert torch.equal(a.novelty.reward(x), b.novelty.reward(x))
    assert np.array_equal(a.q_intrinsic(x.numpy()), b.q_intrinsic(x.numpy()))


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--set", "bonus.kind=rnd"], "bonus.kind = rnd is not used by agent.kind: tabular"),
        (["--set", "agent.kind=dqn", "--set", "bonus.kind=count"], "bonus.kind = count is not used by agent.kind: dqn"),
        (["--set", "agent.kind=dqn", "--set", "bonus.kind=rnd", "--set", "bonus.scale=-0.5"], "bonus.scale = -0.5"),
        (["--set", "agent.kind=dqn", "--set", "bonus.kind=novelty"], "bonus.kind"),
    ],
)
def test_bad_novelty_settings_are_one_line_errors(tmp_path, capsys, argv, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------- observed safety statuses
GRID16 = ["env.kwargs={size: 16, seed: 1, dynamics: sideways, p: 0.85, random_start: true}"]


def test_observed_statuses_replace_the_network_on_entered_cells(tmp_path):
    """With ``safety.observed`` the tables hold, on every cell entered, its status as
    the environment reports it (exactly 0 or 1 here), the network's ``u`` on the others,
    and ``Q_s`` is Eq. 23 on those; the counts are every state entered (the starts of
    every episode and every product step)."""
    import torch

    prep = prepare(load_config(None, [*GRID, *TINY, *GRID16, "train.episodes=2", "safety.observed=true"]))
    train(prep, tmp_path / "run", progress=False)
    run = prep.runner.state[0]
    safety, env = run.safety, run.env
    seen = safety.visits > 0
    assert seen.any() and (~seen).any()
    with open(tmp_path / "run" / "metrics.csv") as f:
        steps = [int(r["steps"]) for r in csv.DictReader(f)]
    steps, episodes = sum(steps), len(steps)
    assert safety.visits.sum() == steps + episodes * env.n
    tables = safety.tables()
    status = (~env.unsafe_of).astype(np.float64)
    assert np.array_equal(tables.us[seen], status[seen])
    with torch.no_grad():
        u_net = safety.u(torch.as_tensor(env.table)).numpy()
    assert np.allclose(tables.us[~seen], u_net[~seen])
    assert not np.allclose(u_net[seen], status[seen], atol=1e-3)  # the network alone differs
    qs = (safety.transition_probs() * tables.us[env.neighbour][:, None, :]).sum(axis=-1)
    assert np.allclose(tables.qs, qs)


def test_observed_off_is_unchanged_and_on_changes_training(tmp_path):
    def rows(name, extra):
        prep = prepare(load_config(None, [*GRID, *TINY, *GRID16, "safety.refresh_interval=10", *extra]))
        train(prep, tmp_path / name, progress=False)
        return (tmp_path / name / "metrics.csv").read_text()

    base = rows("base", [])
    assert rows("off", ["safety.observed=false"]) == base
    assert rows("on", ["safety.observed=true"]) != base


def test_the_checkpoint_holds_the_observed_statuses(tmp_path):
    from deepqsq.training.trainer import Trainer

    over = [*GRID, *TINY, "safety.observed=true"]
    prep = prepare(load_config(None, over))
    train(prep, tmp_path / "run", progress=False)
    fresh = prepare(load_config(None, over)).runner
    fresh.load_state_dict(Trainer.read_checkpoint(tmp_path / "run")["runner"])
    a, b = fresh.state[0].safety, prep.runner.state[0].safety
    assert a.visits.sum() > 0 and np.array_equal(a.visits, b.visits) and np.array_equal(a.safe_visits, b.safe_visits)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--set", "safety.observed=true"], "safety.observed = True is not used by agent.kind: tabular"),
        ([f"--set={o}" for o in NAV] + ["--set", "safety.observed=true"], "safety.observed: observed safety statuses"),
        (["--set", "agent.kind=dqn", "--set", "safety.observed=2"], "safety.observed"),
    ],
    ids=["tabular", "continuous", "ill-typed"],
)
def test_bad_observed_settings_are_one_line_errors(tmp_path, capsys, argv, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()
