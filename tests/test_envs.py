"""Grid layouts, dynamics, gymnasium contracts, vector env = single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from deepqsq.errors import LayoutError
from envs.grid.env import GridWorldEnv, GridWorldVectorEnv
from envs.grid.layout import GridLayout, grid_model, move_probabilities
from envs.grid.paper import SAFE_ABSORBING_LAYOUT, SLIPPERY_LAYOUT
from envs.model_env import ModelEnv


def test_parse_layout_notation():
    lay = GridLayout.parse("S:a . #\nb,c* .* x")
    assert (lay.rows, lay.cols) == (2, 3)
    assert lay.start == (0, 0)
    assert lay.obstacle.tolist() == [[False, False, True], [False, False, False]]
    assert lay.absorbing.tolist() == [[False, False, False], [True, True, False]]
    assert lay.labels[0] == {"a"} and lay.labels[3] == {"b", "c"} and lay.labels[4] == frozenset()
    assert GridLayout.parse(lay.to_text()).to_text() == lay.to_text()


@pytest.mark.parametrize(
    "text, fragment",
    [
        (". .\n.", "row 1 has 1 cells"),
        ("S S", "second start"),
        ("a-b", "not a label"),
        ("", "empty"),
        ("# #", "no free cell"),
        ("a,,b", "not a label"),
    ],
)
def test_bad_layouts(text, fragment):
    with pytest.raises(LayoutError, match=fragment):
        GridLayout.parse(text)


def test_move_probabilities():
    side = move_probabilities("sideways", 0.8)
    assert side[0].tolist() == pytest.approx([0.8, 0.0, 0.1, 0.1])  # up: left/right are perpendicular
    uni = move_probabilities("uniform", 0.15)
    assert np.allclose(uni[3], [0.0375, 0.0375, 0.0375, 0.8875])
    assert np.allclose(side.sum(1), 1) and np.allclose(uni.sum(1), 1)
    with pytest.raises(LayoutError, match="not a probability"):
        move_probabilities("uniform", 1.5)
    with pytest.raises(LayoutError, match="unknown"):
        move_probabilities("slippery", 0.1)


def test_grid_model_blocking_and_absorbing():
    lay = GridLayout.parse(". #\n.* .")
    m = grid_model(lay, "sideways", 0.8)
    # States: (0,0)=0, (1,0)=1, (1,1)=2.
    up, down, left, right = range(4)
    assert dict(m.successors(0, right)) == pytest.approx({0: 0.9, 1: 0.1})  # obstacle right and wall up stay
    assert dict(m.successors(1, up)) == {1: 1.0}  # absorbing
    assert dict(m.successors(2, left)) == pytest.approx({1: 0.8, 2: 0.2})
    assert m.initial.tolist() == pytest.approx([1 / 3] * 3)


def test_paper_grids():
    ex1 = gym.make("deepqsq/SafeAbsorbingGrid-v0")
    m = ex1.unwrapped.model
    assert m.n_states == 19 and m.n_actions == 4
    starts = m.start_states
    assert len(starts) == 15 and not any("c" in m.labels[s] for s in starts)
    ex2 = gym.make("deepqsq/SlipperyGrid-v0").unwrapped
    assert ex2.model.n_states == 100
    assert list(ex2.model.start_states) == [ex2.state_of_cell(0, 9)]
    assert ex2.model.labels[ex2.state_of_cell(2, 6)] == {"unsafe"}
    assert ex2.model.labels[ex2.state_of_cell(5, 4)] == {"goal1"}
    assert ex2.model.labels[ex2.state_of_cell(9, 1)] == {"goal2"}
    assert ex2.dynamics == "uniform" and ex2.p == 0.15


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("deepqsq/GridWorld-v0", {"layout": SAFE_ABSORBING_LAYOUT, "dynamics": "uniform", "p": 0.2}),
        ("deepqsq/GridWorld-v0", {"layout": SAFE_ABSORBING_LAYOUT, "observation": "coords"}),
        ("deepqsq/SafeAbsorbingGrid-v0", {"stochastic": True}),
        ("deepqsq/SlipperyGrid-v0", {}),
    ],
)
def test_check_env(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert isinstance(info["labels"], tuple) and isinstance(info["label_mask"], int)
    assert info["action_mask"].dtype == bool


def test_seeded_reset_and_render():
    env = GridWorldEnv(SLIPPERY_LAYOUT, "uniform", 0.15, render_mode="ansi")
    a = [env.reset(seed=5)[0]] + [env.step(i % 4)[0] for i in range(50)]
    b = [env.reset(seed=5)[0]] + [env.step(i % 4)[0] for i in range(50)]
    assert a == b
    text = env.render()
    assert "@" in text and len(text.splitlines()) == 10


def test_vector_env_matches_single_envs():
    n, seed = 6, 100
    vec = gym.make_vec("deepqsq/SlipperyGrid-v0", num_envs=n)
    assert isinstance(vec.unwrapped, GridWorldVectorEnv)
    singles = [GridWorldEnv(SLIPPERY_LAYOUT, "uniform", 0.15) for _ in range(n)]
    obs_v, _ = vec.reset(seed=seed)
    obs_s = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    assert obs_v.tolist() == obs_s
    rng = np.random.default_rng(0)
    for _ in range(200):
        acts = rng.integers(0, 4, size=n)
        obs_v, *_ = vec.step(acts)
        obs_s = [e.step(int(a))[0] for e, a in zip(singles, acts)]
        assert obs_v.tolist() == obs_s


def test_vector_env_truncation_next_step_autoreset():
    vec = GridWorldVectorEnv(SAFE_ABSORBING_LAYOUT, num_envs=3, max_episode_steps=4)
    vec.reset(seed=0)
    truncs = []
    for _ in range(10):
        _, _, term, trunc, info = vec.step(np.zeros(3, dtype=int))
        truncs.append(trunc.copy())
        assert not term.any()
    truncs = np.array(truncs)
    assert truncs[3].all() and truncs[8].all() and truncs.sum() == 6


def test_unavailable_action_is_noop():
    from deepqsq.models.mdp import ExplicitMDP

    m = ExplicitMDP.from_transitions(["a", "b"], [(0, 0, 1, 1.0), (1, 0, 1, 1.0), (1, 1, 0, 1.0)], [[], ["x"]], 0)
    env = ModelEnv(m)
    env.reset(seed=0)
    obs, _, _, _, info = env.step(1)
    assert obs == 0 and info["action_valid"] is False
    obs, _, _, _, info = env.step(0)
    assert obs == 1 and info["labels"] == ("x",) and info["action_mask"].tolist() == [True, True]


def test_explicit_mdp_id_and_module_prefix(tmp_path):
    import json

    doc = {
        "format": "deepqsq.explicit-mdp/1",
        "actions": ["a", "b"],
        "initial_state": 0,
        "labels": {"1": ["goal"]},
        "transitions": [[0, 0, 1, 1.0], [0, 1, 0, 1.0], [1, 0, 1, 1.0], [1, 1, 1, 1.0]],
    }
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    env = gym.make("deepqsq/ExplicitMDP-v0", path=str(path))
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs == 0 and env.step(0)[4]["labels"] == ("goal",)
    vec = gym.make_vec("deepqsq/ExplicitMDP-v0", num_envs=3, path=str(path))
    obs, _ = vec.reset(seed=0)
    assert obs.tolist() == [0, 0, 0]
    assert vec.step(np.array([0, 1, 0]))[0].tolist() == [1, 0, 1]
    grid = gym.make("envs:deepqsq/GridWorld-v0", layout="S a")
    assert grid.unwrapped.model.n_states == 2


@pytest.mark.parametrize("size", [20, 50, 100])
def test_large_slippery_grids(size):
    env = gym.make("deepqsq/LargeSlipperyGrid-v0", size=size, seed=7)
    base = env.unwrapped
    if size <= 50:
        check_env(base)
    m = base.model
    assert m.n_states <= size * size and {"goal1", "goal2", "unsafe"} <= m.propositions
    # The layout is a function of the seed; the dynamics are the sideways law.
    again = gym.make("deepqsq/LargeSlipperyGrid-v0", size=size, seed=7).unwrapped
    assert again.layout.labels == base.layout.labels
    assert gym.make("deepqsq/LargeSlipperyGrid-v0", size=size, seed=8).unwrapped.layout.labels != base.layout.labels
    s = base.state_of_cell(size // 2, size // 2)
    succ = dict(m.successors(s, 3))  # right, from an interior cell
    assert sorted(succ.values(), reverse=True)[:1] == pytest.approx([0.85]) and sum(succ.values()) == pytest.approx(1)


def test_large_grid_given_layout_and_random_start():
    layout = "S . goal1\n. unsafe .\n. . goal2"
    env = gym.make("deepqsq/LargeSlipperyGrid-v0", layout=layout, random_start=True).unwrapped
    starts = set(env.model.start_states.tolist())
    assert env.state_of_cell(1, 1) not in starts and len(starts) == 8


@pytest.mark.parametrize("headings", [4, 8, 16, 32])
def test_continuous_nav(headings):
    env = gym.make("deepqsq/ContinuousNav-v0", headings=headings, sigma=0.01)
    check_env(env.unwrapped)
    assert env.action_space.n == headings
    obs, info = env.reset(seed=0)
    assert obs.tolist() == pytest.approx([0.1, 0.1]) and info["labels"] == ()
    # Heading 0 points along +x: the mean displacement is (step, 0), the spread sigma.
    world = env.unwrapped.world
    rng = np.random.default_rng(1)
    pos = np.full((20000, 2), 0.5)
    d = world.move(pos, np.zeros(20000, dtype=np.int64), rng.standard_normal((20000, 2))) - pos
    assert d.mean(0) == pytest.approx([0.04, 0.0], abs=5e-4)
    assert d.std(0) == pytest.approx([0.01, 0.01], rel=0.03)


def test_continuous_nav_regions_and_vector_env():
    regions = [
        {"label": "goal1", "circle": [0.5, 0.5, 0.1]},
        {"label": "unsafe", "polygon": [[0, 0], [0.2, 0], [0, 0.2]]},
    ]
    env = gym.make("deepqsq/ContinuousNav-v0", regions=regions, start=None).unwrapped
    w = env.world
    assert w.labels(int(w.label_mask(np.array([[0.52, 0.5]]))[0])) == ("goal1",)
    assert w.labels(int(w.label_mask(np.array([[0.05, 0.05]]))[0])) == ("unsafe",)
    for seed in range(20):  # random starts avoid unsafe regions
        assert "unsafe" not in env.reset(seed=seed)[1]["labels"]
    vec = gym.make_vec("deepqsq/ContinuousNav-v0", num_envs=4, max_episode_steps=3)
    vec.reset(seed=0)
    truncs = [vec.step(np.zeros(4, dtype=np.int64))[3].tolist() for _ in range(3)]
    assert truncs[-1] == [True] * 4 and truncs[0] == [False] * 4
    with pytest.raises(Exception, match="headings"):
        gym.make("deepqsq/ContinuousNav-v0", headings=5)


def test_the_environment_contract_of_our_ids_and_of_a_plain_env():
    from deepqsq.contract import GridGeometry, describe
    from deepqsq.envspec import make_env
    from envs.grid.paper import PHI1, PHI2

    ex1 = describe(make_env("deepqsq/SafeAbsorbingGrid-v0"))
    assert ex1.default_formula == PHI1 and ex1.label_names == ("a", "b", "c") and ex1.label_noise == 0.0
    assert isinstance(ex1.grid, GridGeometry) and (ex1.grid.rows, ex1.grid.cols) == (5, 4)
    assert ex1.model.n_states == len(ex1.grid.cells) == 19
    assert describe(make_env("deepqsq/SlipperyGrid-v0")).default_formula == PHI2
    nav = describe(make_env("deepqsq/ContinuousNav-v0"))
    assert nav.model is None and nav.grid is None and nav.default_formula.startswith("GF goal1")
    assert nav.batched(("goal1",), ("unsafe",), 3).n == 3
    explicit = describe(gym.make("deepqsq/ExplicitMDP-v0", model=ex1.model))
    assert explicit.model is ex1.model and explicit.grid is None and explicit.default_formula is None
    plain = describe(gym.make("FrozenLake-v1"))
    assert (plain.label_names, plain.model, plain.grid, plain.batched, plain.default_formula) == (
        None,
        None,
        None,
        None,
        None,
    )

    class Declares(gym.Wrapper):
        label_names = ("goal", "hole")

    assert describe(Declares(gym.make("FrozenLake-v1"))).label_names == ("goal", "hole")


def test_label_noise_flips_the_safety_sensor_at_its_rate():
    from deepqsq.errors import LayoutError
    from envs.grid.paper import safe_absorbing_grid

    env = safe_absorbing_grid(stochastic=True, label_noise=0.3)
    env.reset(seed=1)
    flips = [env.step(int(a))[4]["sensor_flipped"] for a in np.random.default_rng(0).integers(0, 4, 4000)]
    assert abs(np.mean(flips) - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 4000)
    clean = safe_absorbing_grid()
    clean.reset(seed=1)
    assert "sensor_flipped" not in clean.step(0)[4]
    with pytest.raises(LayoutError, match="label_noise"):
        safe_absorbing_grid(label_noise=1.0)


def test_tabular_learner_draws_the_environments_label_noise():
    """With Eq. 21's running estimate, a safe cell observed n times under 30% sensor
    noise has u_s close to 0.7 (1.0 without noise)."""
    from deepqsq.config import load_config
    from deepqsq.errors import ConfigError
    from deepqsq.training.run import prepare

    def trained(noise):
        sets = [
            "train.runs=1",
            "train.episodes=40",
            "train.steps_per_episode=100",
            "safety.noisy_labels=true",
            f"env.kwargs={{stochastic: true, label_noise: {noise}}}",
        ]
        prep = prepare(load_config(None, sets))
        r = prep.runner
        r.warm_up()
        for ep in range(1, 41):
            r.begin_episode(ep)
            r.advance(100)
            r.end_episode()
        unsafe = prep.model.label_mask(prep.task.unsafe)
        seen = (r.safety.ns[0] >= 30) & ~unsafe
        return r.safety.us[0][seen]

    assert np.all(trained(0.0) == 1.0)
    noisy = trained(0.3)
    assert len(noisy) >= 5 and abs(noisy.mean() - 0.7) < 0.08
    with pytest.raises(ConfigError, match="label_noise"):
        prepare(load_config(None, ["agent.kind=dqn", "env.kwargs={label_noise: 0.1}"]))
