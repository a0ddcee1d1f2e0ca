"""``deepqsq/WaterWorld-v0``: the published maps as data, the physics on hand-checked
steps (acceleration and its clip, wall bounces, balls passing through), the events
(once per contact, one step after the move that made it, several at once), the
observation, one-line errors and the gymnasium contract."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from deepqsq.errors import EnvError
from envs.rm.water_maps import MAPS

NONE, UP, RIGHT, DOWN, LEFT = range(5)


def _state(agent_pos, balls, agent_vel=(0.0, 0.0)):
    return {
        "agent": {"pos": list(agent_pos), "vel": list(agent_vel), "radius": 15, "vel_delta": 30.0, "vel_max": 90.0},
        "balls": [{"color": c, "pos": list(p), "vel": list(v), "radius": 15} for c, p, v in balls],
    }


def test_the_published_maps():
    assert len(MAPS) == 11
    for m in MAPS:
        assert sorted(b["color"] for b in m["balls"]) == sorted("aabbccddeeff")
        assert all(0 <= x <= 400 for b in m["balls"] for x in b["pos"]) and m["agent"]["vel"] == [0.0, 0.0]
        assert all(abs(np.hypot(*b["vel"]) - 30.0) < 1e-9 for b in m["balls"])  # speed 30


def test_acceleration_is_clipped_and_moves_the_agent():
    env = gym.make("deepqsq/WaterWorld-v0", state=_state((200, 200), [("a", (50, 50), (0, 0))])).unwrapped
    env.reset(seed=0)
    xs = []
    for _ in range(4):
        env.step(RIGHT)
        xs.extend([env.agent_vel[0], env.agent_pos[0]])
    assert xs == pytest.approx([30, 203, 60, 209, 90, 218, 90, 227])
    env.step(UP)
    assert env.agent_vel == pytest.approx([90, 30]) and env.agent_pos == pytest.approx([236, 203])


def test_a_ball_bounces_off_a_wall_and_passes_through_others():
    env = gym.make(
        "deepqsq/WaterWorld-v0", state=_state((300, 300), [("a", (20, 100), (-100, 0)), ("b", (40, 100), (-100, 0))])
    ).unwrapped
    env.reset(seed=0)
    env.step(NONE)
    # a: 20 - 10 = 10 < 15: back against the wall at 15, velocity reversed; b: 30, no wall
    assert env.pos[0] == pytest.approx([15, 100]) and env.vel[0] == pytest.approx([100, 0])
    assert env.pos[1] == pytest.approx([30, 100]) and env.vel[1] == pytest.approx([-100, 0])
    env.step(NONE)  # they meet and pass through each other
    assert env.pos[0] == pytest.approx([25, 100]) and env.pos[1] == pytest.approx([20, 100])


def test_events_fire_once_per_contact_one_step_late_and_several_at_once():
    balls = [("a", (140, 100), (-100, 0)), ("b", (100, 140), (0, -100)), ("c", (300, 300), (0, 0))]
    env = gym.make("deepqsq/WaterWorld-v0", state=_state((100, 100), balls)).unwrapped
    _, info = env.reset(seed=0)
    assert info["labels"] == ()
    seen = [env.step(NONE)[4]["labels"] for _ in range(4)]
    # distances 40 -> 30 after the first move: the contact is read at the start of step 2;
    # both balls arrive together; they stay in contact (no new event), then leave
    assert seen == [(), ("a", "b"), (), ()]


def test_the_observation_by_hand():
    env = gym.make(
        "deepqsq/WaterWorld-v0", state=_state((100, 200), [("a", (300, 100), (30, 0))], agent_vel=(90, -45))
    ).unwrapped
    obs, _ = env.reset(seed=0)
    want = [100 / 400, 200 / 400, 90 / 90, -45 / 90, 200 / 400, -100 / 400, (30 - 90) / 120, (0 + 45) / 120]
    assert obs == pytest.approx(np.array(want, dtype=np.float32))


def test_a_state_from_a_json_file(tmp_path):
    path = tmp_path / "world.json"
    path.write_text(json.dumps(MAPS[3]))
    a = gym.make("deepqsq/WaterWorld-v0", state=str(path)).unwrapped
    b = gym.make("deepqsq/WaterWorld-v0", map=3).unwrapped
    assert np.array_equal(a.reset(seed=0)[0], b.reset(seed=0)[0])


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"map": 11}, "map = 11; the published maps are 0-10"),
        ({"map": 1, "state": MAPS[0]}, "map or state, not both"),
        ({"state": {"agent": {}}}, "a mapping with 'agent' and 'balls'"),
        ({"state": _state((1, 1), [("z", (5, 5), (0, 0))])}, "ball 'z' needs a colour"),
        ({"state": "/no/such/file.json"}, "water world state '/no/such/file.json'"),
    ],
)
def test_bad_states_are_one_line_errors(kwargs, fragment):
    with pytest.raises(EnvError, match=fragment.replace("(", r"\(").replace(")", r"\)")) as err:
        gym.make("deepqsq/WaterWorld-v0", **kwargs)
    assert "\n" not in str(err.value)


def test_check_env_and_the_default_task():
    from deepqsq.tasks import get_task

    env = gym.make("deepqsq/WaterWorld-v0", map=2)
    check_env(env.unwrapped)
    assert env.unwrapped.default_formula == get_task("water/t10").formula


def test_the_array_copies_and_the_vector_env_follow_the_single_env():
    """Deep mode's batched copies and ``gymnasium.make_vec`` step the same physics as
    the single env: same observations and events under the same random actions on a
    published map (600 steps, every colour met), and the vector env truncates at
    ``max_episode_steps`` and resets on the next step."""
    from deepqsq.tasks import get_task
    from envs.rm.water_batch import WaterBatchEnv

    single = gym.make("deepqsq/WaterWorld-v0", map=4).unwrapped
    task_aps = ("a", "b", "c", "d", "e", "f")
    batch = single.batched(task_aps, ("f",), 3)
    assert isinstance(batch, WaterBatchEnv) and batch.feature_dim == 52
    vec = gym.make_vec("deepqsq/WaterWorld-v0", num_envs=3, vectorization_mode="vector_entry_point", map=4)
    rng = np.random.default_rng(0)
    obs, _ = single.reset(seed=0)
    batch.reset(np.arange(3), rng)
    vobs, _ = vec.reset(seed=0)
    assert np.array_equal(batch.features()[1], obs) and np.array_equal(vobs[2], obs)
    fired = set()
    for _ in range(600):
        a = int(rng.integers(5))
        obs, _, _, _, info = single.step(a)
        actions = np.array([0, a, 0])
        batch.step(actions, np.array([1]), rng)  # only row 1 moves
        vobs, _, _, trunc, vinfo = vec.step(np.array([a, a, a]))
        want = sum(1 << "abcdef".index(c) for c in info["labels"])
        fired.update(info["labels"])
        assert np.array_equal(batch.features()[1], obs) and np.array_equal(vobs[0], obs)
        assert batch.letters()[1] == want and vinfo["label_mask"][0] == want
        assert batch.unsafe()[1] == ("f" in info["labels"])
        assert not trunc.any()
    assert len(fired) >= 3  # the random walk met several colours
    assert np.array_equal(batch.features()[0], batch.features()[2])  # rows 0 and 2 never moved
    assert get_task("water/t10").formula == single.default_formula
    capped = gym.make_vec("deepqsq/WaterWorld-v0", num_envs=2, vectorization_mode="vector_entry_point", map=0)
    capped.unwrapped.max_episode_steps = 3
    start, _ = capped.reset(seed=0)
    steps = [capped.step(np.array([2, 2])) for _ in range(4)]
    assert [s[3].tolist() for s in steps] == [[False, False], [False, False], [True, True], [False, False]]
    assert not np.array_equal(steps[2][0], start) and np.array_equal(steps[3][0], start)  # reset on step 4
