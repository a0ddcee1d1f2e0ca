"""``deepqsq/CraftWorld-v0``: the published maps as data, moves by hand, a custom map as
text or a file, bad maps as one-line errors, and the gymnasium contract."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from deepqsq.errors import LayoutError
from envs.rm.craft_maps import MAPS

UP, DOWN, LEFT, RIGHT = range(4)


def _next(env, s: int, a: int) -> int:
    m = env.model
    hit = np.flatnonzero((m.src == s) & (m.act == a))
    assert len(hit) == 1 and m.prob[hit[0]] == 1.0
    return int(m.dst[hit[0]])


@pytest.mark.parametrize("index", range(11))
def test_every_published_map_is_read_cell_for_cell(index):
    env = gym.make("deepqsq/CraftWorld-v0", map=index).unwrapped
    rows = [r for r in MAPS[index].split("\n") if r]
    assert len(rows) == 41 and {len(r) for r in rows} == {41}
    for r, row in enumerate(rows):
        for c, ch in enumerate(row):
            if ch == "X":
                with pytest.raises(ValueError):
                    env.state_of_cell(r, c)
                continue
            s = env.state_of_cell(r, c)
            assert env.model.labels[s] == (frozenset({ch}) if ch.islower() else frozenset())
            assert env.model.initial[s] == (1.0 if ch == "A" else 0.0)
    counts = {p: int(sum(p in lab for lab in env.model.labels)) for p in "abcdefgh"}
    assert counts == {"a": 5, "b": 2, "c": 2, "d": 5, "e": 2, "f": 5, "g": 2, "h": 2}


def test_moves_by_hand():
    env = gym.make("deepqsq/CraftWorld-v0", map=0).unwrapped
    start = int(env.model.initial.argmax())
    assert tuple(env.cells[start]) == (20, 20)
    assert tuple(env.cells[_next(env, start, UP)]) == (19, 20)
    assert tuple(env.cells[_next(env, start, RIGHT)]) == (20, 21)
    corner = env.state_of_cell(1, 1)
    assert _next(env, corner, UP) == corner and _next(env, corner, LEFT) == corner  # the wall
    assert tuple(env.cells[_next(env, corner, DOWN)]) == (2, 1)


def test_a_custom_map_as_text_or_a_file(tmp_path):
    text = "XXXXX\nXa  X\nX AbX\nXXXXX\n"
    path = tmp_path / "map.txt"
    path.write_text(text)
    for layout in (text, str(path)):
        env = gym.make("deepqsq/CraftWorld-v0", layout=layout).unwrapped
        assert env.model.n_states == 6 and sorted(env.model.propositions) == ["a", "b"]
        assert tuple(env.cells[int(env.model.initial.argmax())]) == (2, 2)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"map": 11}, "map = 11; the published maps are 0-10"),
        ({"layout": "XXX\nX X\nXXX"}, "0 start cells"),
        ({"layout": "XXXX\nXA?X\nXXXX"}, "cell (1, 2) '?'"),
        ({"layout": "XXXX\nXA X\nXXX"}, "row 2 has 3 characters"),
        ({"map": 1, "layout": "XXX\nXAX\nXXX"}, "map or layout, not both"),
    ],
)
def test_bad_maps_are_one_line_errors(kwargs, fragment):
    with pytest.raises(LayoutError, match=fragment.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")) as err:
        gym.make("deepqsq/CraftWorld-v0", **kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kwargs", [{}, {"map": 4, "observation": "rowcol"}])
def test_check_env(kwargs):
    env = gym.make("deepqsq/CraftWorld-v0", **kwargs)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["labels"] == ()


def test_the_default_task_is_the_single_task():
    from deepqsq.config import load_config
    from deepqsq.tasks import get_task
    from deepqsq.training.run import prepare

    prep = prepare(load_config(None, ["env.id=deepqsq/CraftWorld-v0", "env.kwargs={map: 2}", "train.runs=1"]))
    assert prep.task.formula == get_task("craft/t10").formula
