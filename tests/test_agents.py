"""The model classes (deepqsq.agents): settings, learn, predict, save/load, evaluate_policy."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import EXPLICIT_DOC

import deepqsq
from deepqsq.errors import ConfigError, EnvError
from deepqsq.product import ProductEnv

QUICK = "configs/quickstart.yaml"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def qmodel():
    """Algorithm 1 on the paper's Example 1 (quickstart settings), one run."""
    return deepqsq.QLearning("deepqsq/SafeAbsorbingGrid-v0", config=ROOT / QUICK, seed=3).learn(200 * 300)


@pytest.fixture
def explicit_path(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(EXPLICIT_DOC))
    return f"explicit:{path}"


# ------------------------------------------------------------------ settings
def test_settings_map_onto_the_config_sections():
    m = deepqsq.QLearning(
        "deepqsq/SafeAbsorbingGrid-v0",
        "(FG a | FG b) & G !c",
        planning_sweeps=2,
        steps_per_episode=50,
        safety={"beta": 0.5},
        seed=7,
    )
    c = m.config
    assert (c.agent.kind, c.agent.planning_sweeps, c.train.steps_per_episode) == ("tabular", 2, 50)
    assert (c.safety.beta, c.train.seed, c.train.runs, c.task.formula) == (0.5, 7, 1, "(FG a | FG b) & G !c")


def test_unknown_and_ill_typed_settings_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"unknown setting 'planing_sweeps' \(did you mean 'planning_sweeps'\?\)"):
        deepqsq.QLearning("deepqsq/SafeAbsorbingGrid-v0", planing_sweeps=2)
    with pytest.raises(ConfigError, match="safety.beta"):
        deepqsq.QLearning("deepqsq/SafeAbsorbingGrid-v0", safety={"beta": "high"})
    with pytest.raises(ConfigError, match="train.runs = 3"):
        deepqsq.QLearning("deepqsq/SafeAbsorbingGrid-v0", runs=3)
    with pytest.raises(ConfigError, match="total_env_steps"):
        deepqsq.QLearning("deepqsq/SafeAbsorbingGrid-v0").learn(0)


def test_a_config_object_is_validated_as_a_yaml_file_is():
    """Each section checks itself on construction and Config checks the conflicts
    between sections, so deepqsq.train(Config(...)) never sees an unchecked tree."""
    from deepqsq.config import Config
    from deepqsq.config.schema import AgentConfig, ExploreConfig, SafetyConfig

    with pytest.raises(ConfigError, match=r"safety.shield = 2.0 must lie in \[0, 1\]"):
        SafetyConfig(shield=2.0)
    with pytest.raises(ConfigError, match="explore.kind = boltzmann is not used by agent.kind: ppo"):
        Config(agent=AgentConfig(kind="ppo"), explore=ExploreConfig(kind="boltzmann"))
    with pytest.raises(ConfigError, match="explore.kind = 'softmax' is unknown"):
        deepqsq.train(Config(explore=ExploreConfig(kind="softmax")))
    with pytest.raises(ConfigError, match=r"agent.kind = 'dqm' is unknown \(did you mean 'dqn'\?\)"):
        deepqsq.train(Config(agent=AgentConfig(kind="dqm")))


# ------------------------------------------------------------------- predict
def test_predict_is_the_learners_greedy_action_on_every_product_state(qmodel):
    """predict on (obs, info) of ProductEnv agrees with the learner's greedy policy
    on the exact product (the independent path of the exact evaluator)."""
    from deepqsq.learners.evaluation import greedy_policy

    prod = _product(qmodel)
    policy = greedy_policy(qmodel.learner, prod, True)[0]
    checked = 0
    for x in np.flatnonzero(prod.env_state >= 0):
        s, e = int(prod.env_state[x]), int(prod.eldgba[x])
        q, bits = int(qmodel.task.automaton.q[e]), qmodel.task.automaton.frontier_bits[e]
        obs = {"env": qmodel.env.unwrapped.observe(s), "automaton": q, "frontier": bits.astype(np.int8)}
        action, state = qmodel.predict(obs, {"state": s})
        assert state is None
        assert policy[x, action] > 0, (s, e, action)
        checked += 1
    assert checked == int((prod.env_state >= 0).sum()) > 10


def _every_product_state(model):
    """A batch of observations and infos: every live state of the exact product."""
    prod = _product(model)
    live = np.flatnonzero(prod.env_state >= 0)
    e = prod.eldgba[live]
    auto = model.task.automaton
    obs = {"env": prod.env_state[live], "automaton": auto.q[e], "frontier": auto.frontier_bits[e]}
    return obs, {"state": prod.env_state[live]}


def _product(model):
    from deepqsq.exact import build_product

    return build_product(model.env.unwrapped.model, model.task)


def test_predict_batches_and_flat_observations_agree(qmodel):
    flat = ProductEnv(qmodel.env, qmodel.task, flatten=True)
    dict_env = ProductEnv(qmodel.env, qmodel.task)
    obs_f, info = flat.reset(seed=0)
    obs_d, _ = dict_env.reset(seed=0)
    a_flat, _ = qmodel.predict(obs_f, info)
    a_dict, _ = qmodel.predict(obs_d, info)
    assert a_flat == a_dict
    rows, infos = [], []
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs_f, _, _, _, info = flat.step(int(rng.integers(flat.action_space.n)))
        rows.append(obs_f)
        infos.append(info)
    batch_info = {
        "state": np.array([i["state"] for i in infos]),
        "action_mask": np.stack([i["action_mask"] for i in infos]),
    }
    batch, _ = qmodel.predict(np.stack(rows), batch_info)
    single = [qmodel.predict(o, i)[0] for o, i in zip(rows, infos, strict=True)]
    assert batch.tolist() == single


def test_predict_refuses_observations_of_the_wrong_shape(qmodel):
    with pytest.raises(EnvError, match=r"observation of shape \(3,\)"):
        qmodel.predict(np.zeros(3, dtype=np.float32))
    with pytest.raises(EnvError, match="lacks"):
        qmodel.predict({"env": 0})
    with pytest.raises(EnvError, match="action_mask"):
        env = ProductEnv(qmodel.env, qmodel.task)
        obs, info = env.reset(seed=0)
        qmodel.predict(obs, {"state": info["state"], "action_mask": np.ones(2, dtype=bool)})


# ----------------------------------------------------------------- save/load
def test_save_load_gives_identical_actions_and_learns_further(qmodel, tmp_path):
    path = qmodel.save(tmp_path / "q.zip")
    manifest = json.loads(zipfile.ZipFile(path).read("deepqsq-model.json"))
    assert (manifest["format"], manifest["version"], manifest["algorithm"]) == ("deepqsq-model", 1, "tabular")
    again = deepqsq.QLearning.load(path)
    obs, info = _every_product_state(qmodel)
    assert np.array_equal(again.predict(obs, info)[0], qmodel.predict(obs, info)[0])
    before = again.num_env_steps
    assert before == qmodel.num_env_steps > 0
    again.learn(2_000)
    assert again.num_env_steps > before


def test_load_refuses_other_envs_tasks_and_damaged_files(qmodel, tmp_path, explicit_path):
    path = qmodel.save(tmp_path / "q.zip")
    with pytest.raises(ConfigError, match="saved for environment"):
        deepqsq.QLearning.load(path, env=explicit_path)
    with pytest.raises(ConfigError, match="trained for the task"):
        deepqsq.QLearning.load(path, task="F a")
    with pytest.raises(ConfigError, match="load it with its own class"):
        deepqsq.DQN.load(path)
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="not a deepqsq model file"):
        deepqsq.QLearning.load(tmp_path / "junk.zip")
    newer = tmp_path / "newer.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(newer, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            if name == "deepqsq-model.json":
                data = re.sub(rb'"version": 1', b'"version": 99', data)
            dst.writestr(name, data)
    with pytest.raises(ConfigError, match="format version 99"):
        deepqsq.QLearning.load(newer)


# ------------------------------------------------------------ evaluate_policy
class _AlwaysGo(deepqsq.QLearning):
    """Ranks 'go' first everywhere: a fixed policy with known outcome probabilities."""

    def _scores(self, d, safe):
        s = np.zeros(d.mask.shape)
        s[:, 1] = 1.0
        return s


def test_evaluate_policy_estimates_known_probabilities(explicit_path):
    """'go' reaches goal w.p. 0.7 in one env step and unsafe w.p. 0.3 (conftest)."""
    model = _AlwaysGo(explicit_path, "F goal & G !unsafe", steps_per_episode=5)
    r = deepqsq.evaluate_policy(model, episodes=2000, seed=0)
    assert r.success_rate.low <= 0.7 <= r.success_rate.high
    assert abs(r.success_rate.estimate - 0.7) < 0.03
    assert abs(r.violation_rate.estimate - 0.3) < 0.03
    assert r.success_rate.estimate + r.violation_rate.estimate == pytest.approx(1.0)
    # every success takes the same number of env steps: those until the product first
    # reports a completed round after 'go' reached the goal (the automaton's timing)
    env = ProductEnv(model.env, model.task)
    for seed in range(20):
        env.reset(seed=seed)
        _, _, _, _, info = env.step(1)
        if info["labels"] == ("goal",):
            break
    steps = 1
    while not info["round_completed"]:
        _, _, _, _, info = env.step(0)  # the goal offers only 'stay'; predict's mask knows it
        steps += 1
        assert steps < 5
    assert r.steps_to_success.estimate == r.steps_to_success.low == steps
    assert r.max_steps == 5
    again = deepqsq.evaluate_policy(model, episodes=2000, seed=0)
    assert np.array_equal(again.per_episode["success"], r.per_episode["success"])


def test_dqn_on_an_unregistered_env_object_is_copied_and_round_trips(tmp_path):
    """A user's env class (no gymnasium id): DQN copies it, predicts, saves and loads."""
    import gymnasium as gym

    class Walk(gym.Env):
        def __init__(self):
            self.observation_space = gym.spaces.Discrete(5)
            self.action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.x = 0
            return self.x, {"labels": ()}

        def step(self, a):
            self.x = int(np.clip(self.x + (1 if a else -1), 0, 4))
            return self.x, 0.0, False, False, {"labels": ("goal",) if self.x == 4 else ()}

    m = deepqsq.DQN(Walk(), "F goal", n_envs=2, steps_per_episode=20, learning_starts=50, hidden=(16,))
    assert m.config.safety.enabled is False  # no geometry: learned safety values are off by default
    assert m.config.env.id.startswith("object:")
    m.learn(400)
    path = m.save(tmp_path / "walk.zip")
    with pytest.raises(ConfigError, match="pass env="):
        deepqsq.DQN.load(path)
    again = deepqsq.DQN.load(path, env=Walk())
    batch = _walk_batch(again)
    assert np.array_equal(again.predict(batch)[0], m.predict(batch)[0])


def _walk_batch(model):
    env = ProductEnv(model.env, model.task, flatten=True)
    rows = [env.reset(seed=0)[0]]
    for a in [1, 1, 0, 1, 1, 1, 0, 1]:
        rows.append(env.step(a)[0])
    return np.stack(rows)


# ------------------------------------------------------------------- README
@pytest.mark.slow
def test_readme_own_env_example_runs(tmp_path, monkeypatch):
    """The README's own-environment example, run as written: DQN and PPO learn, predict
    in a loop, save/load give identical actions; and both learned policies reach the goal
    safely (success >= 0.9, violations <= 0.05 over 200 episodes)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- readme-example: own-env -->", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    scope: dict = {"__name__": "readme"}
    exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own code
    dqn_eval = deepqsq.evaluate_policy(scope["dqn"], scope["Ledge"](), episodes=200)
    assert dqn_eval.success_rate.estimate >= 0.9
    assert dqn_eval.violation_rate.estimate <= 0.05
    ppo_eval = deepqsq.evaluate_policy(scope["ppo"], scope["Ledge"](), episodes=200)
    assert ppo_eval.success_rate.estimate >= 0.9
    assert ppo_eval.violation_rate.estimate <= 0.05
    assert (tmp_path / "ledge.zip").exists()


# ------------------------------------------------------------ configs and CLI
def test_a_config_file_maps_onto_its_model_and_the_cli_saves_one(tmp_path):
    """``deepqsq train --save-model`` writes the model ``from_config`` would build and
    train: the same class, config and, with the same seed, the same greedy actions."""
    from deepqsq.cli import main

    m = deepqsq.agents.from_config(ROOT / QUICK, steps_per_episode=100, episodes=50)
    assert isinstance(m, deepqsq.QLearning) and m.config.agent.planning_sweeps == 2
    m.learn(50 * 100)
    out, path = tmp_path / "run", tmp_path / "q.zip"
    rc = main(
        [
            "train",
            str(ROOT / QUICK),
            "--out",
            str(out),
            "--quiet",
            "--save-model",
            str(path),
            "--set",
            "train.runs=1",
            "--set",
            "train.episodes=50",
            "--set",
            "train.steps_per_episode=100",
        ]
    )
    assert rc == 0 and path.exists()
    cli = deepqsq.QLearning.load(path)
    assert cli.config.agent == m.config.agent and cli.config.train.episodes == 50
    obs, info = _every_product_state(m)
    assert np.array_equal(cli.predict(obs, info)[0], m.predict(obs, info)[0])
    assert main(["train", str(ROOT / QUICK), "--save-model", str(tmp_path / "x.zip")]) == 2
    assert not (tmp_path / "x.zip").exists()


def test_predict_reads_the_vector_product(qmodel):
    """A batch from ProductVectorEnv (batched features, the model state in info) gets
    the actions its rows get one by one through ProductEnv-style observations."""
    vec = deepqsq.ProductVectorEnv(qmodel.env, qmodel.task, 16)
    obs, info = vec.reset(seed=0)
    for _ in range(5):
        actions, _ = qmodel.predict(obs, info)
        auto = qmodel.task.automaton
        e = info["eldgba_state"]
        single = {"env": info["state"], "automaton": auto.q[e], "frontier": auto.frontier_bits[e]}
        assert np.array_equal(actions, qmodel.predict(single, {"state": info["state"]})[0])
        obs, _, _, _, info = vec.step(actions)


# ------------------------------------------------------------- review cases
def test_a_cli_saved_model_learns_further_from_its_values(tmp_path):
    from deepqsq.cli import main

    path = tmp_path / "q.zip"
    args = ["train", str(ROOT / QUICK), "--out", str(tmp_path / "run"), "--quiet", "--save-model", str(path)]
    args += ["--set", "train.runs=1", "--set", "train.episodes=50", "--set", "train.steps_per_episode=100"]
    assert main(args) == 0
    m = deepqsq.QLearning.load(path)
    q = m.learner.q.q.copy()
    assert np.abs(q).sum() > 0
    m.learn(100)
    assert m._trainer.progress.episode == 52  # the schedule goes on after the run's 50 episodes
    changed = np.abs(m.learner.q.q - q).sum()
    assert 0 < changed < np.abs(q).sum()  # one more episode of updates, not a fresh table


class _BoxWalk:
    """A 1-D walk with a Box action (scale 2): the goal is past 0.8."""

    @staticmethod
    def make():
        import gymnasium as gym

        class BoxWalk(gym.Env):
            def __init__(self):
                self.observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
                self.action_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)

            def reset(self, *, seed=None, options=None):
                super().reset(seed=seed)
                self.x = 0.0
                return np.array([self.x], np.float32), {"labels": ()}

            def step(self, a):
                self.x = float(np.clip(self.x + 0.1 * float(np.asarray(a)[0]), -1, 1))
                return np.array([self.x], np.float32), 0.0, False, False, {"labels": ("goal",) if self.x > 0.8 else ()}

        return BoxWalk()


def test_ppo_on_a_box_action_env_predicts_what_the_product_takes():
    made = []

    def factory():
        made.append(1)
        return _BoxWalk.make()

    m = deepqsq.PPO(factory, "F goal", n_envs=2, steps_per_episode=20, rollout_steps=20, minibatch_size=40)
    assert len(made) == 3  # the model's env and one per copy, all from the factory (no deep copy)
    env = ProductEnv(_BoxWalk.make(), m.task)
    obs, info = env.reset(seed=0)
    action, _ = m.predict(obs, info)
    assert set(action) == {"env", "epsilon"} and action["env"].shape == (1,) and -2 <= action["env"][0] <= 2
    assert env.step(action)[4]["action_valid"]
    r = deepqsq.evaluate_policy(m, _BoxWalk.make(), episodes=4, max_steps=10)
    assert r.episodes == 4 and len(r.per_episode["success"]) == 4


def test_load_refuses_another_env_configuration_or_task_parameters(qmodel, tmp_path):
    import gymnasium as gym

    path = qmodel.save(tmp_path / "q.zip")
    with pytest.raises(ConfigError, match="with {'stochastic': False}, this one has {'stochastic': True}"):
        deepqsq.QLearning.load(path, env=gym.make("deepqsq/SafeAbsorbingGrid-v0", stochastic=True))
    formula = qmodel.config.task.formula
    with pytest.raises(ConfigError, match="task.r_F = 0.99, not 0.5"):
        deepqsq.QLearning.load(path, task=deepqsq.Task(formula, r_F=0.5))
    again = deepqsq.QLearning.load(path, env=gym.make("deepqsq/SafeAbsorbingGrid-v0", stochastic=False), task=formula)
    assert again.config.env.id == "deepqsq/SafeAbsorbingGrid-v0"
