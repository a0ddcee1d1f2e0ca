"""``deepqsq/OfficeWorld-v0``: the published layout and doors on hand-checked moves,
shortest task completions against an independent simulation of the published code,
the gymnasium contract, and ``task.name`` in a config."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from deepqsq.tasks import RewardMachine, get_task
from deepqsq.tasks.registry import OFFICE_LETTERS
from envs.rm.office import office_walls

UP, DOWN, LEFT, RIGHT = range(4)


def _office():
    return gym.make("deepqsq/OfficeWorld-v0").unwrapped


def _at(env, x: int, y: int) -> int:
    """The state of the published cell ``(x, y)`` (``y = 0`` the bottom row)."""
    return env.state_of_cell(8 - y, x)


def _next(env, s: int, a: int) -> int:
    m = env.model
    hit = np.flatnonzero((m.src == s) & (m.act == a))
    assert len(hit) == 1 and m.prob[hit[0]] == 1.0  # deterministic
    return int(m.dst[hit[0]])


@pytest.mark.parametrize(
    "start, action, end",
    [
        ((2, 1), RIGHT, (3, 1)),  # the start room's door to the east (y = 1)
        ((2, 0), RIGHT, (2, 0)),  # a wall
        ((2, 1), UP, (2, 2)),
        ((2, 2), UP, (2, 2)),  # no door between the bottom and middle rows at x = 2
        ((1, 2), UP, (1, 3)),  # ... at x = 1 there is
        ((10, 3), DOWN, (10, 2)),
        ((4, 5), UP, (4, 6)),  # middle to top at x = 1, 4, 7, 10
        ((5, 5), UP, (5, 5)),
        ((3, 4), LEFT, (3, 4)),  # no east-west doors in the middle row
        ((8, 7), RIGHT, (9, 7)),
        ((0, 0), LEFT, (0, 0)),  # the border
        ((11, 8), UP, (11, 8)),
    ],
)
def test_moves_by_hand(start, action, end):
    env = _office()
    assert _next(env, _at(env, *start), action) == _at(env, *end)


def test_the_published_layout():
    env = _office()
    assert env.model.n_states == 108 and len(office_walls()) == 120
    labels = env.model.labels
    assert labels[_at(env, 2, 1)] == frozenset() and env.model.initial[_at(env, 2, 1)] == 1.0
    where = {
        name: sorted((x, y) for x in range(12) for y in range(9) if name in labels[_at(env, x, y)])
        for name in OFFICE_LETTERS.values()
    }
    assert where["coffee"] == [(3, 6), (8, 2)] and where["mail"] == [(7, 4)] and where["office"] == [(4, 4)]
    assert where["plant"] == [(1, 4), (4, 1), (4, 7), (7, 1), (7, 7), (10, 4)]
    assert all(len(lab) <= 1 for lab in labels)


@pytest.mark.parametrize("task, steps", [("office/t1", 15), ("office/t2", 29), ("office/t3", 29), ("office/t4", 30)])
def test_shortest_completion_from_the_start(task, steps):
    """Breadth-first search over (cell, machine state) with the published machine;
    the lengths agree with an independent simulation of the published code under the
    reading that a plant ends the episode without reward."""
    env = _office()
    rm = RewardMachine.parse(get_task(task).machine, OFFICE_LETTERS)
    start = (int(env.model.initial.argmax()), rm.initial)
    dist, queue, best = {start: 0}, deque([start]), None
    while queue and best is None:
        s, u = queue.popleft()
        for a in range(4):
            d = _next(env, s, a)
            nu, reward, done = rm.step(u, env.model.labels[d])
            if done:
                best = dist[(s, u)] + 1 if reward > 0 and best is None else best
            elif (d, nu) not in dist:
                dist[(d, nu)] = dist[(s, u)] + 1
                queue.append((d, nu))
    assert best == steps


@pytest.mark.parametrize("kwargs", [{}, {"observation": "rowcol"}])
def test_check_env(kwargs):
    env = gym.make("deepqsq/OfficeWorld-v0", **kwargs)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["labels"] == ()
    _, _, _, _, info = env.step(RIGHT)
    assert isinstance(info["labels"], tuple)


def test_a_config_names_the_task(tmp_path):
    from deepqsq.config import load_config
    from deepqsq.training.run import prepare

    over = ["env.id=deepqsq/OfficeWorld-v0", "task.name=office/t1", "train.runs=1", "train.episodes=2"]
    prep = prepare(load_config(None, over))
    assert prep.task.formula == get_task("office/t1").formula
    assert prepare(load_config(None, over[:1] + over[2:])).task.formula == get_task("office/t3").formula  # the default


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--set", "task.name=office/t9"], "task.name = 'office/t9' is not a registered task"),
        (
            ["--set", "task.name=office/t1", "--set", "task.formula=F office"],
            "task.name = 'office/t1' and task.formula are both set",
        ),
    ],
)
def test_bad_task_names_are_one_line_errors(tmp_path, capsys, extra, fragment):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), "--set", "env.id=deepqsq/OfficeWorld-v0", *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not (tmp_path / "o").exists()


def _shortest_actions(env, rm) -> list[int]:
    """The actions of one shortest completion (breadth-first search with parents)."""
    start = (int(env.model.initial.argmax()), rm.initial)
    parent, queue = {start: None}, deque([start])
    while queue:
        s, u = queue.popleft()
        for a in range(4):
            d = _next(env, s, a)
            nu, reward, done = rm.step(u, env.model.labels[d])
            if done and reward > 0:
                path, node = [a], (s, u)
                while parent[node] is not None:
                    node, act = parent[node]
                    path.append(act)
                return path[::-1]
            if not done and (d, nu) not in parent:
                parent[(d, nu)] = ((s, u), a)
                queue.append((d, nu))
    raise AssertionError("no completion")


@pytest.mark.parametrize("task", ["office/t1", "office/t4"])
def test_on_accept_terminate_ends_the_episode_when_the_task_is_done(task):
    """Along a shortest completion the product pays nothing until the last step, which
    is paid as accepting (reward 1 - r_F) and terminal; with ``on_accept: continue`` the
    same step does not end the episode and the automaton's own acceptance comes one step
    later (Spot marks the ``true`` loop). A plant ends it under ``on_violation: terminate``."""
    from deepqsq.product import ProductEnv

    spec = get_task(task)
    base = _office()
    actions = _shortest_actions(base, RewardMachine.parse(spec.machine, OFFICE_LETTERS))
    for on_accept in ("terminate", "continue"):
        env = ProductEnv(gym.make("deepqsq/OfficeWorld-v0"), spec.formula, r_F=0.9, on_accept=on_accept)
        env.reset(seed=0)
        stop = on_accept == "terminate"
        for i, a in enumerate(actions):
            _, reward, terminated, truncated, info = env.step(a)
            last = i == len(actions) - 1
            assert reward == pytest.approx(0.1 if last and stop else 0.0)
            assert terminated == (last and stop) and not truncated
        if not stop:
            _, reward, terminated, _, info = env.step(UP)
            assert reward == pytest.approx(0.1) and info["accepting"] and not terminated
    env = ProductEnv(gym.make("deepqsq/OfficeWorld-v0"), spec.formula, on_accept="terminate", on_violation="terminate")
    env.reset(seed=0)
    for a in (RIGHT, RIGHT):  # (2, 1) -> (3, 1) -> the plant at (4, 1)
        _, reward, terminated, _, info = env.step(a)
    assert terminated and reward == 0.0 and info["labels"] == ("plant",)


def test_on_accept_terminate_needs_a_co_safe_task():
    from deepqsq.errors import ConfigError
    from deepqsq.product import Task

    with pytest.raises(ConfigError, match="task.on_accept = terminate: the automaton of 'GF a' has no state"):
        Task("GF a", on_accept="terminate")
    assert Task("F a", on_accept="terminate").done.any()
