"""Exploration strategies of the tabular learner: counterfactual updates over automaton
states (``agent.counterfactual``), optimistic initialisation (``agent.q_init``) and the
count bonus (section ``bonus``), on hand-computed steps; switched off they leave
training bit for bit as it was."""

from __future__ import annotations

import numpy as np
import pytest

from deepqsq.config import load_config
from deepqsq.learners.bonus import count_bonus, intrinsic_update
from deepqsq.training.run import prepare, train

RIGHT = 3  # GridWorld actions: up, down, left, right
LINE = ["env.id=deepqsq/GridWorld-v0", "env.kwargs.layout=['S a b c']", "task.formula=GF a & GF b & G !c"]
ONE_STEP = ["agent.learning_rate=constant", "agent.alpha=1.0", "safety.enabled=false", "explore.kind=greedy"]


def _one_step(overrides, action):
    """A runner after one step from the start state with ``action`` (made the greedy
    choice by a tiny nudge of its ``Q``), with ``alpha = 1`` so each updated ``Q`` is
    its target."""
    prep = prepare(load_config(None, ["train.runs=1", "train.plots=false", *ONE_STEP, *overrides]))
    runner = prep.runner
    runner.warm_up()
    runner.begin_episode(1)
    s0, e0 = int(runner.state.s[0]), int(runner.state.e[0])
    runner.q.q[0, s0, e0, action] += 1e-9
    runner.advance(1)
    return prep, runner, s0, e0


def test_counterfactual_update_by_hand():
    """One move S -> a, learned in every live frontier state. Each first visit of an
    accepting set is an accepting transition of the E-LDGBA (reward 1 - r_F, discount
    r_F): from "nothing seen" (the run's own state) and from "b seen" (which completes
    the round); from "a seen" it is nothing new (reward 0, gamma_F). The sink is not
    updated (it starts at 0, not q_init: its value is known); without the option only
    the run's own state is."""
    r_F, q0 = 0.9, 0.5
    prep, runner, s0, e0 = _one_step(
        [*LINE, f"task.r_F={r_F}", "agent.counterfactual=true", f"agent.q_init={q0}"], RIGHT
    )
    auto = prep.task.automaton
    s1 = int(runner.state.s[0])
    assert prep.model.labels[s1] == frozenset({"a"})
    gamma_F = prep.config.task.gamma_F
    live = [e for e in range(auto.n_states) if not auto.sink[e]]
    assert len(live) == 3  # frontier: nothing seen, a seen, b seen
    got = {}
    for e in range(auto.n_states):
        if auto.sink[e]:
            assert runner.q.count[0, s0, e].sum() == 0 and (runner.q.q[0, s0, e] == 0.0).all()  # known: 0
            continue
        assert runner.q.count[0, s0, e, RIGHT] == 1 and runner.q.count[0, s0, e].sum() == 1
        got[e] = runner.q.q[0, s0, e, RIGHT]
    # By hand: q0 everywhere at s1, so the target is reward + discount * q0.
    accepting = (1 - r_F) + r_F * q0
    plain = gamma_F * q0
    assert sorted(got.values()) == pytest.approx(sorted([plain, accepting, accepting]), abs=1e-15)
    assert got[e0] == pytest.approx(accepting, abs=1e-15)
    # The same step without the option updates the run's own state only.
    _, off, _, _ = _one_step([*LINE, f"task.r_F={r_F}", f"agent.q_init={q0}"], RIGHT)
    assert off.q.count[0, s0].sum() == 1 and off.q.count[0, s0, e0, RIGHT] == 1


def test_counterfactual_eps_moves_by_hand():
    """The paper's Example 1 formula offers ε-moves (jumps to FG a / FG b) in its
    initial state only: after one move into a plain cell, every live state's ε-moves
    there are learned, each target ``0 + gamma_F * q_init`` (the environment does not
    move, and nothing at the cell entered has been updated yet)."""
    q0 = 0.25
    layout = "env.kwargs.layout=['S . a', 'b . c']"
    options = ["env.id=deepqsq/GridWorld-v0", layout, "task.formula=(FG a | FG b) & G !c"]
    prep, runner, s0, e0 = _one_step([*options, "agent.counterfactual=true", f"agent.q_init={q0}"], RIGHT)
    auto, n_env = prep.task.automaton, prep.model.n_actions
    s1 = int(runner.state.s[0])
    gamma_F = prep.config.task.gamma_F
    learned = 0
    for e in range(auto.n_states):
        for k in range(auto.n_eps):
            t = auto.eps_next[e, k]
            n = runner.q.count[0, s1, e, n_env + k]
            if t < 0 or auto.sink[e]:
                assert n == 0
                continue
            assert n == 1 and runner.q.q[0, s1, e, n_env + k] == pytest.approx(gamma_F * q0, abs=1e-15)
            learned += 1
    assert learned == auto.n_eps >= 2  # both jumps of the initial state


def test_count_bonus_by_hand_and_decay():
    scale = 0.2
    assert [count_bonus(scale, n) for n in (0, 1, 4, 100)] == pytest.approx([0.0, 0.2, 0.1, 0.02])
    # A terminal pair updated at alpha = 1/n: Q_int is the mean of scale / sqrt(k), k <= n.
    qi = np.zeros((1, 1, 1, 1))
    values = []
    for n in range(1, 51):
        intrinsic_update(qi, 1.0 / n, 0, 0, 0, 0, count_bonus(scale, n), 0.9, 0, 0, True, np.array([True]))
        values.append(qi[0, 0, 0, 0])
    mean = np.cumsum(scale / np.sqrt(np.arange(1, 51))) / np.arange(1, 51)
    assert values == pytest.approx(mean.tolist(), abs=1e-15)
    assert all(b < a for a, b in zip(values, values[1:]))  # it decays as the count grows
    # Bootstrapping: a non-terminal pair at alpha = 1 earns r + gamma max Q_int(x').
    qi = np.zeros((1, 2, 1, 2))
    qi[0, 1, 0] = [0.3, 0.7]
    intrinsic_update(qi, 1.0, 0, 0, 0, 1, 0.1, 0.5, 1, 0, False, np.array([True, False]))
    assert qi[0, 0, 0, 1] == pytest.approx(0.1 + 0.5 * 0.3)  # the max over U(x') only


def test_untried_pairs_rank_first():
    """``Q_int`` starts at ``scale / (1 - gamma)``: a pair's first update keeps it there
    (bonus ``scale`` plus the optimistic rest), its second lowers it below every untried
    pair, so the selector moves on to an untried action."""
    scale, gamma = 0.3, 0.9
    top = scale / (1 - gamma)
    qi = np.full((1, 1, 1, 4), top)  # one state, four self-loop actions
    mask = np.ones(4, dtype=bool)
    intrinsic_update(qi, 1.0, 0, 0, 0, 2, count_bonus(scale, 1), gamma, 0, 0, False, mask)
    assert qi[0, 0, 0].tolist() == pytest.approx([top] * 4)
    intrinsic_update(qi, 1.0, 0, 0, 0, 2, count_bonus(scale, 2), gamma, 0, 0, False, mask)
    assert qi[0, 0, 0, 2] == pytest.approx(scale / np.sqrt(2) + gamma * top) and qi[0, 0, 0, 2] < top
    assert np.argmax(qi[0, 0, 0]) != 2


def test_the_bonus_in_the_kernel(tmp_path):
    """One step: the pair taken holds ``scale + gamma * top`` (= ``top``), the task's Q
    is what it is without the bonus; after training, the pairs tried most have the
    lowest intrinsic values and untried pairs keep the start."""
    prep, runner, s0, e0 = _one_step([*LINE, "bonus.kind=count", "bonus.scale=0.3"], RIGHT)
    top = 0.3 / (1 - 0.9)
    assert runner.q_int[0, s0, e0, RIGHT] == pytest.approx(top)
    _, off, _, _ = _one_step(LINE, RIGHT)
    assert runner.q.q[0, s0, e0, RIGHT] == off.q.q[0, s0, e0, RIGHT] == pytest.approx(0.01)  # no bonus in Q
    trained, _ = _trained(tmp_path, "bonus", ["bonus.kind=count", "bonus.scale=0.3"])
    count, qi = trained.q.count, trained.q_int
    assert (qi[count == 0] == pytest.approx(top)) and (count == 0).any()
    assert (qi[count >= 3] < top).all() and (count >= 3).any()


def _line_with_model(overrides):
    """The line world ``S a b c`` with two moves observed, S -> a and a -> b (RIGHT)."""
    from deepqsq.safety.tabular import observe_transition

    prep = prepare(load_config(None, ["train.runs=1", "train.plots=false", *LINE, *overrides]))
    runner, model = prep.runner, prep.model
    cell = {next(iter(lab)) if lab else ".": s for s, lab in enumerate(model.labels)}
    start = int(np.flatnonzero(model.initial)[0])
    S = runner.safety
    observe_transition(S.succ, S.cnt, S.nsa, 0, start, RIGHT, cell["a"])
    observe_transition(S.succ, S.cnt, S.nsa, 0, cell["a"], RIGHT, cell["b"])
    return prep, runner, start, cell


def test_planning_by_hand():
    """Value iteration on the learned model, r_F = 0.9: from "a seen", entering b
    completes the round (reward 0.1, b's pairs untried: 0); from "nothing seen",
    entering a is accepting (0.1 + 0.9 * 0.1 = 0.19). Untried pairs keep q_init."""
    from deepqsq.learners.planning import plan

    prep, runner, start, cell = _line_with_model(["task.r_F=0.9", "agent.planning_sweeps=3"])
    auto, letter = prep.task.automaton, prep.task.ldgba.letter
    e0 = int(runner.tables.start_e[start])
    e_a = int(auto.next[e0, letter(("a",))])
    plan(runner.tables, runner.q, runner.safety, 3)
    q = runner.q.q[0]
    assert q[cell["a"], e_a, RIGHT] == pytest.approx(0.1, abs=1e-15)
    assert q[start, e0, RIGHT] == pytest.approx(0.19, abs=1e-15)
    untried = np.ones(q.shape, dtype=bool)
    untried[[start, cell["a"]], :, RIGHT] = False
    assert (q[untried] == 0).all()
    assert runner.q.count.sum() == 0  # planning is not counted as experience


def test_planning_with_optimism_is_r_max():
    """q_init = 1 on untried pairs flows through the plan: from "nothing seen", a -> b
    is accepting (b is a new set: 0.1) and b's untried pairs are worth 1, so it is
    worth 0.1 + 0.9 * 1; the untried pairs themselves keep 1 until tried."""
    from deepqsq.learners.planning import plan

    prep, runner, start, cell = _line_with_model(["task.r_F=0.9", "agent.q_init=1.0", "agent.planning_sweeps=1"])
    auto, letter = prep.task.automaton, prep.task.ldgba.letter
    e0 = int(runner.tables.start_e[start])
    e_b = int(auto.next[e0, letter(("b",))])
    plan(runner.tables, runner.q, runner.safety, 1)
    q = runner.q.q[0]
    # From "nothing seen", entering b is accepting too (a new set): 0.1 + 0.9 * 1.
    assert q[cell["a"], e0, RIGHT] == pytest.approx(0.1 + 0.9 * 1.0, abs=1e-15)
    assert q[cell["b"], e_b].tolist() == [1.0] * q.shape[-1]


TINY = ["train.runs=2", "train.episodes=6", "train.steps_per_episode=120", "train.plots=false"]
GRID = [
    "env.id=deepqsq/LargeSlipperyGrid-v0",
    "env.kwargs={size: 12, seed: 1, dynamics: sideways, p: 0.85, random_start: true}",
    "task.formula=GF goal1 & GF goal2 & G !unsafe",
    "agent.learning_rate=constant",
]


def _trained(tmp_path, name, overrides):
    prep = prepare(load_config(None, [*TINY, *GRID, *overrides]))
    train(prep, tmp_path / name, progress=False)
    return prep.runner, (tmp_path / name / "metrics.csv").read_text()


@pytest.mark.parametrize(
    "off",
    [
        ["bonus.kind=none", "bonus.scale=5.0", "bonus.gamma=0.5", "bonus.key=env"],
        ["bonus.kind=count", "bonus.scale=0.0"],
        ["agent.counterfactual=false", "agent.q_init=0.0", "agent.planning_sweeps=0"],
    ],
    ids=["bonus-none", "bonus-scale-0", "defaults"],
)
def test_switched_off_is_bit_for_bit_unchanged(tmp_path, off):
    base, base_rows = _trained(tmp_path, "base", [])
    other, rows = _trained(tmp_path, "off", off)
    assert rows == base_rows
    assert np.array_equal(other.q.q, base.q.q) and np.array_equal(other.q.count, base.q.count)


@pytest.mark.parametrize(
    "option", [["agent.counterfactual=true"], ["agent.q_init=1.0"], ["bonus.kind=count"], ["agent.planning_sweeps=1"]]
)
def test_each_option_changes_training(tmp_path, option):
    base, _ = _trained(tmp_path, "base", [])
    other, _ = _trained(tmp_path, "on", option)
    assert not np.array_equal(other.q.q, base.q.q)


def test_the_checkpoint_holds_the_intrinsic_table(tmp_path):
    from deepqsq.training.trainer import Trainer

    runner, _ = _trained(tmp_path, "run", ["bonus.kind=count", "agent.counterfactual=true"])
    saved = Trainer.read_checkpoint(tmp_path / "run")["runner"]["q_int"]
    assert saved.any() and np.array_equal(saved, runner.q_int)
    fresh = prepare(load_config(None, [*TINY, *GRID, "bonus.kind=count"])).runner
    fresh.load_state_dict(Trainer.read_checkpoint(tmp_path / "run")["runner"])
    assert np.array_equal(fresh.q_int, runner.q_int)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--set", "bonus.scale=-1"], "bonus.scale = -1.0 must be 0 or more"),
        (["--set", "bonus.kind=rnd"], "bonus.kind"),
        (["--set", "bonus.gamma=1.0"], "bonus.gamma = 1.0 must lie in [0, 1)"),
        (["--set", "dqn.counterfactual=true"], "dqn.counterfactual has moved: use agent.counterfactual"),
        (["--set", "agent.kind=dqn", "--set", "bonus.kind=count"], "bonus.kind = count is not used by agent.kind: dqn"),
        (["--set", "agent.kind=dqn", "--set", "agent.q_init=1"], "agent.q_init = 1.0 is not used by agent.kind: dqn"),
        (["--set", "agent.planning_sweeps=-1"], "agent.planning_sweeps = -1 must be 0 or more"),
        (
            ["--set", "agent.kind=dqn", "--set", "safety.enabled=false", "--set", "agent.planning_sweeps=2"],
            "agent.planning_sweeps = 2: deep planning runs on the learned transition network",
        ),
    ],
)
def test_bad_exploration_values_are_one_line_errors(tmp_path, capsys, argv, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()
