"""The product wrapper (Definition 4, Eq. 11-15) and the batched product."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from deepqsq.errors import EnvError
from deepqsq.product import ProductEnv, ProductVectorEnv, Task
from envs.grid.env import GridWorldEnv
from envs.grid.paper import PHI1, PHI2, safe_absorbing_grid, slippery_grid

UP, DOWN, LEFT, RIGHT = range(4)


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
@pytest.mark.parametrize("flatten", [False, True])
@pytest.mark.parametrize("make, formula", [(lambda: safe_absorbing_grid(stochastic=True), PHI1), (slippery_grid, PHI2)])
def test_check_env_on_products(make, formula, flatten):
    env = ProductEnv(make(), formula, flatten=flatten, shaping=True)
    check_env(env)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].shape == (env.action_space.n,)


def test_rewards_discounts_and_eps_by_hand():
    env = ProductEnv(GridWorldEnv("S a* c"), "FG a & G !c", r_F=0.9, gamma_F=0.99)
    assert env.action_space.n == 5  # four moves and one ε-action
    obs, info = env.reset(seed=0)
    assert info["labels"] == () and not info["accepting"]
    assert info["action_mask"].tolist() == [True] * 4 + [True]  # the jump is offered at once
    obs, r, term, trunc, info = env.step(RIGHT)
    assert (r, info["discount"], info["accepting"]) == (0.0, 0.99, False)
    assert info["labels"] == ("a",)
    q_before = obs["automaton"]
    obs, r, term, trunc, info = env.step(4)  # ε: jump to the FG a component
    assert info["epsilon"] and info["action_valid"] and r == 0.0 and info["discount"] == 0.99
    assert obs["env"] == 1 and obs["automaton"] != q_before
    assert info["action_mask"].tolist() == [True] * 4 + [False]  # no ε in Q_D
    for _ in range(3):
        obs, r, term, trunc, info = env.step(UP)  # absorbing: stays on a
        assert r == pytest.approx(0.1) and info["discount"] == 0.9
        assert info["accepting"] and info["round_completed"]  # f = 1
    obs, r, term, trunc, info = env.step(4)  # ε unavailable: a no-op
    assert not info["action_valid"] and r == 0.0


def test_violation_continue_and_terminate():
    for mode, expect_term in (("continue", False), ("terminate", True)):
        env = ProductEnv(GridWorldEnv("S . c a"), "GF a & G !c", on_violation=mode)
        env.reset(seed=0)
        _, _, term, _, info = env.step(RIGHT)
        assert not term and not info["violated"] and not info["unsafe"]
        _, _, term, _, info = env.step(RIGHT)
        assert info["unsafe"] and info["violated"] and info["rejected"]
        assert term is expect_term
        _, _, _, _, info = env.step(LEFT)
        assert info["violated"] and not info["unsafe"]  # the automaton stays in the sink


def test_flatten_layout():
    env = ProductEnv(GridWorldEnv("S a* c"), "FG a & G !c", flatten=True)
    obs, _ = env.reset(seed=0)
    n_env, n_q, f = 3, env.task.ldgba.n_states, env.task.ldgba.n_sets
    assert obs.shape == (n_env + n_q + f,) and obs.dtype == np.float32
    assert obs[:n_env].tolist() == [1, 0, 0]
    assert obs[n_env : n_env + n_q].sum() == 1
    assert obs[n_env + n_q :].tolist() == [1.0] * f


def test_shaping_rewards_first_visits_per_round():
    # GF(x & F y): Spot reads it as GF x & GF y, two sets; T_Phi0 holds the unmarked states.
    env = ProductEnv(GridWorldEnv("S x . y"), "GF(x & F y)", r_F=0.9, gamma_F=0.99, shaping=True)
    task = env.task
    assert task.shaping_initial.any()
    env.reset(seed=0)
    rewards = [env.step(a)[1] for a in (RIGHT, RIGHT, LEFT, RIGHT, RIGHT, LEFT, RIGHT)]
    # x: accepting (0.1). '.': first visit of (q, T={F2}) -> bonus 0.99 * 0.1.
    # x again: nothing left to remove, no bonus (x's state is accepting-type).
    # '.': visited already -> 0. y: accepting, completes the round (0.1), T_Phi reset.
    # '.': (q, T={F1}) is new -> bonus; y->'.'->... see the table below.
    plain = ProductEnv(GridWorldEnv("S x . y"), "GF(x & F y)", r_F=0.9, gamma_F=0.99)
    plain.reset(seed=0)
    base = [plain.step(a)[1] for a in (RIGHT, RIGHT, LEFT, RIGHT, RIGHT, LEFT, RIGHT)]
    bonus = np.array(rewards) - np.array(base)
    assert base[0] == pytest.approx(0.1) and base[3] == 0.0 and base[4] == pytest.approx(0.1)
    assert bonus[1] == pytest.approx(0.099)
    assert bonus[2] == 0.0 and bonus[3] == 0.0 and bonus[4] == 0.0
    assert bonus[5] == pytest.approx(0.099)  # new round: '.' with T = {F1} is unvisited again
    assert bonus[6] == 0.0


def test_missing_proposition_warns():
    with pytest.warns(UserWarning, match="never produces zz"):
        ProductEnv(GridWorldEnv("S a"), "F zz")


def _lake_product(formula, r_F):
    lake = gym.make("FrozenLake-v1", is_slippery=False)
    cell = lake.unwrapped.desc.astype(str).ravel()

    def labeler(obs, info):
        return {"G": ("goal",), "H": ("hole",)}.get(cell[int(obs)], ())

    return ProductEnv(lake, formula, labeler=labeler, r_F=r_F, gamma_F=0.999)


LAKE_PATH = [1, 1, 2, 2, 1, 2]
"""FrozenLake 4x4 (0 left, 1 down, 2 right, 3 up): 0 -> 4 -> 8 -> 9 -> 10 -> 14 -> 15 (G), no hole."""


@pytest.mark.parametrize("formula", ["F goal & G !hole", "G !hole"])
def test_any_gymnasium_env_with_labeler(formula):
    r_F = 0.9
    env = _lake_product(formula, r_F)
    task = env.task
    obs, info = env.reset(seed=0)
    # The reward law of Eq. 11-12 recomputed along the path from the automaton tables
    # alone: reward 1 - r_F and discount r_F on accepting transitions, else 0 and gamma_F.
    e = int(task.automaton.next[task.automaton.initial, task.ldgba.letter(())])
    cells, rewards, discounts, expected_r, expected_d = [], [], [], [], []
    for a in [*LAKE_PATH, 2]:
        obs, r, term, trunc, info = env.step(a)
        cells.append(int(obs["env"]))
        rewards.append(r)
        discounts.append(info["discount"])
        letter = task.ldgba.letter(info["labels"])
        acc = bool(task.automaton.accepting[e, letter])
        e = int(task.automaton.next[e, letter])
        expected_r.append(1 - r_F if acc else 0.0)
        expected_d.append(r_F if acc else 0.999)
        assert info["eldgba_state"] == e and info["accepting"] == acc
        if term:
            break
    assert cells == [4, 8, 9, 10, 14, 15] and term  # G ends the episode, no step after it
    assert info["labels"] == ("goal",) and not info["violated"]
    assert rewards == pytest.approx(expected_r, abs=1e-15) and discounts == pytest.approx(expected_d)
    total = sum(rewards)
    if formula == "G !hole":
        # Safety only: one state in every accepting set (f = 1), so every safe step
        # completes a round: 6 rewards of 1 - r_F, the discounted return 1 - r_F^6.
        assert total == pytest.approx(6 * (1 - r_F))
        assert sum(r_F**t * rw for t, rw in enumerate(rewards)) == pytest.approx(1 - r_F**6)
    else:
        # Spot's acceptance of F goal lies on the loop *after* goal (the edge into it
        # carries no mark), and FrozenLake terminates in G: no accepting step is taken.
        assert total == 0.0
    with pytest.raises(EnvError, match="labeler"):
        bare = ProductEnv(gym.make("FrozenLake-v1"), "F goal")
        bare.reset(seed=0)


def test_rejects_actions_neither_discrete_nor_box():
    base = gym.make("Pendulum-v1")
    assert isinstance(ProductEnv(base, "F a").action_space, gym.spaces.Dict)  # Box: docs/ppo.md
    base.unwrapped.action_space = gym.spaces.MultiDiscrete([2, 2])
    with pytest.raises(EnvError, match="Discrete or Box"):
        ProductEnv(base, "F a")


@pytest.mark.parametrize("shaping", [False, True])
def test_vector_env_matches_single(shaping):
    """Row i of ProductVectorEnv seeded per row follows ProductEnv seeded alike, step for
    step (same states, E-LDGBA states, rewards, discounts and flags)."""
    seeds = [11, 12, 13, 14]
    task = Task(PHI1, shaping=shaping)
    singles = [ProductEnv(safe_absorbing_grid(stochastic=True), task) for _ in seeds]
    vec = ProductVectorEnv(singles[0].unwrapped, task, len(seeds))
    infos = [env.reset(seed=s)[1] for env, s in zip(singles, seeds)]
    _, vinfo = vec.reset(seed=seeds)
    assert vinfo["eldgba_state"].tolist() == [i["eldgba_state"] for i in infos]
    assert vinfo["state"].tolist() == [i["state"] for i in infos]
    rng = np.random.default_rng(1)
    for t in range(400):
        masks = vinfo["action_mask"]
        acts = np.array(
            [rng.choice(np.flatnonzero(m)) if rng.random() < 0.9 else rng.integers(0, m.size) for m in masks]
        )
        _, reward, term, trunc, vinfo = vec.step(acts)
        assert not term.any() and not trunc.any()
        for i, env in enumerate(singles):
            obs, r, _, _, info = env.step(int(acts[i]))
            assert obs["env"] == vinfo["state"][i]
            assert info["eldgba_state"] == vinfo["eldgba_state"][i]
            assert r == pytest.approx(reward[i], abs=1e-15)
            assert info["discount"] == vinfo["discount"][i]
            assert np.array_equal(info["action_mask"], vinfo["action_mask"][i])
            for key in ("accepting", "round_completed", "violated", "unsafe", "epsilon", "action_valid"):
                assert info[key] == bool(vinfo[key][i]), key
        if t % 97 == 96:
            for env in singles:
                env.reset()
            _, vinfo = vec.reset()


def test_vector_env_resets_finished_rows_in_the_same_step():
    """on_violation terminate: a row that violates ends, reports its last observation in
    final_obs and starts anew in the same step; a time limit truncates."""
    task = Task("GF a & G !c", on_violation="terminate")
    vec = ProductVectorEnv(safe_absorbing_grid(stochastic=True), task, 8, max_episode_steps=30)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (8, vec.single_observation_space.shape[0])
    rng = np.random.default_rng(0)
    ended = truncated_seen = 0
    for _ in range(300):
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in info["action_mask"]])
        obs, _, term, trunc, info = vec.step(acts)
        if term.any():
            rows = np.flatnonzero(term)
            assert info["final_info"]["violated"][rows].all()
            assert not info["violated"][rows].any()  # the new episode's first state
            assert info["_final_obs"].tolist() == (term | trunc).tolist()
            final_e = info["final_info"]["eldgba_state"][rows]
            q_width = task.ldgba.n_states
            width = obs.shape[1] - q_width - task.ldgba.n_sets
            assert (info["final_obs"][rows, width : width + q_width].argmax(1) == task.automaton.q[final_e]).all()
            ended += len(rows)
        truncated_seen += int(trunc.sum())
        assert not (term & trunc).any()
    assert ended > 0 and truncated_seen > 0
    with pytest.raises(EnvError, match="one action per row"):
        vec.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(EnvError, match="actions must lie"):
        vec.step(np.full(8, 99))


def _stay_model():
    from deepqsq.models.mdp import ExplicitMDP

    # 'stay' is unavailable in s0 (which is labelled a).
    return ExplicitMDP.from_transitions(
        ["go", "stay"], [(0, 0, 1, 1.0), (1, 0, 0, 1.0), (1, 1, 1, 1.0)], [["a"], []], 0
    )


def test_unavailable_action_is_a_noop_in_the_product():
    from envs.model_env import ModelEnv

    env = ProductEnv(ModelEnv(_stay_model()), "GF a")
    _, info0 = env.reset(seed=0)
    for _ in range(3):
        obs, r, term, trunc, info = env.step(1)
        assert r == 0.0 and not info["accepting"] and not info["round_completed"] and not info["action_valid"]
        assert info["eldgba_state"] == info0["eldgba_state"] and obs["env"] == 0
    vec = ProductVectorEnv(ModelEnv(_stay_model()), Task("GF a"), 1)
    vec.reset(seed=0)
    _, reward, _, _, info = vec.step(np.array([1]))
    assert reward[0] == 0.0 and not info["accepting"][0] and not info["action_valid"][0] and info["state"][0] == 0
    with pytest.raises(EnvError, match="actions must lie"):
        vec.step(np.array([7]))
    with pytest.raises(EnvError, match="actions must lie"):
        vec.step(np.array([-1]))


def test_task_unsafe_string_is_one_label():
    assert Task("G !unsafe", unsafe="unsafe").unsafe == ("unsafe",)


class _Walk(gym.Env):
    """0..4 on a line, ``goal`` at 4; terminates there; actions Discrete(2, start=1)."""

    def __init__(self):
        self.observation_space = gym.spaces.Discrete(5)
        self.action_space = gym.spaces.Discrete(2, start=1)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0
        return self.x, {"labels": ()}

    def step(self, a):
        assert a in (1, 2), a
        self.x = min(4, self.x + 1) if a == 2 else max(0, self.x - 1)
        return self.x, 0.0, self.x == 4, False, {"labels": ("goal",) if self.x == 4 else ()}


def test_the_environments_own_end_and_action_start_are_honoured():
    """ProductEnv steps Discrete(2, start=1) with start + a; both products end the
    episode when the environment terminates."""
    single = ProductEnv(_Walk(), "GF goal")
    single.reset(seed=0)
    ends = [single.step(1)[2] for _ in range(4)]
    assert ends == [False, False, False, True]
    vec = ProductVectorEnv(_Walk(), "GF goal", 2)
    vec.reset(seed=0)
    ends = [vec.step(np.array([1, 0]))[2].tolist() for _ in range(4)]
    assert ends == [[False, False]] * 3 + [[True, False]]
