"""Deep mode: Double DQN targets, masking, learned transition law, network policy evaluation."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import interrupt_then_checkpoint

from deepqsq.config import load_config
from deepqsq.deep.dqn import double_dqn_targets
from deepqsq.deep.networks import CategoricalTransition, MixtureTransition
from deepqsq.exact import build_product, policy_satisfaction
from deepqsq.learners.evaluation import greedy_policy, monte_carlo
from deepqsq.training.run import prepare, train

ROOT = Path(__file__).resolve().parents[1]
DEEP_CONFIGS = sorted((ROOT / "configs" / "deep").glob("*.yaml"))
TINY = [
    "train.runs=1",
    "train.episodes=3",
    "train.steps_per_episode=40",
    "dqn.n_envs=2",
    "dqn.learning_starts=20",
    "dqn.batch_size=16",
    "train.plots=false",
]


def test_double_dqn_targets_by_hand():
    q_online = torch.tensor([[1.0, 5.0, 2.0], [0.0, 1.0, 9.0], [3.0, 2.0, 1.0]])
    q_target = torch.tensor([[10.0, 20.0, 30.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
    mask = torch.tensor([[True, True, True], [True, True, False], [True, True, True]])
    reward = torch.tensor([0.01, 0.0, 0.5])
    discount = torch.tensor([0.99, 0.9, 0.99999])
    terminal = torch.tensor([False, False, True])
    y = double_dqn_targets(q_online, q_target, mask, reward, discount, terminal)
    # Row 0: online argmax 1 -> target 20. Row 1: the unavailable action 2 (online 9) is
    # skipped, argmax 1 -> target 5. Row 2: terminal, no bootstrap.
    assert y.tolist() == pytest.approx([0.01 + 0.99 * 20.0, 0.9 * 5.0, 0.5])
    none = double_dqn_targets(
        q_online[:1], q_target[:1], torch.zeros(1, 3, dtype=torch.bool), reward[:1], discount[:1], terminal[:1]
    )
    assert none.tolist() == pytest.approx([0.01])


@pytest.mark.filterwarnings("ignore:No target network updater")
def test_matches_torchrl_dqn_loss():
    from tensordict import TensorDict
    from torch import nn
    from torchrl.data import Categorical
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss

    torch.manual_seed(0)
    b, d, u, gamma = 32, 5, 4, 0.9
    net = nn.Sequential(nn.Linear(d, 16), nn.ReLU(), nn.Linear(16, u))
    actor = QValueActor(module=net, in_keys=["observation"], spec=Categorical(u))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loss = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, double_dqn=True, action_space="categorical")
        loss.make_value_estimator(gamma=gamma)
    obs, nobs = torch.randn(b, d), torch.randn(b, d)
    act = torch.randint(0, u, (b,))
    rew = torch.rand(b, 1)
    done = torch.rand(b, 1) < 0.3
    td = TensorDict(
        {
            "observation": obs,
            "action": act,
            "next": TensorDict({"observation": nobs, "reward": rew, "done": done, "terminated": done}, [b]),
        },
        [b],
    )
    theirs = float(loss(td)["loss"].detach())
    with torch.no_grad():
        y = double_dqn_targets(
            net(nobs), net(nobs), torch.ones(b, u, dtype=torch.bool), rew[:, 0], torch.full((b,), gamma), done[:, 0]
        )
    ours = float(nn.HuberLoss(delta=1.0)(net(obs).gather(1, act[:, None])[:, 0], y))
    assert ours == pytest.approx(theirs, rel=1e-6)


def _expected_mask(runner, run):
    """``U(x)`` recomputed from the model and the automaton: the env actions available
    in the env state, then the ε-actions the automaton state offers."""
    return np.concatenate(
        [runner.model.available[run.env.state], runner.task.automaton.eps_available[run.product.e]], axis=1
    )


def test_eps_actions_are_masked_when_acting():
    # The paper's Example 1 task: ε-actions (jumps to FG a, FG b) exist in the initial
    # automaton state only, so with uniform exploration masks change along the runs.
    config = load_config(
        None, ["agent.kind=dqn", *TINY, "explore.kind=egreedy", "explore.start=1.0", "explore.schedule=constant"]
    )
    runner = prepare(config).runner
    run = runner.state[0]
    n_env = run.product.n_env_actions
    assert run.product.n_actions > n_env  # the task has ε-actions
    run.product.reset(np.arange(run.env.n), run.rng)
    run.active[:] = True
    offered = refused = 0
    for _ in range(60):
        mask = run.product.action_mask()
        assert np.array_equal(mask, _expected_mask(runner, run))
        offered += int(mask[:, n_env:].any(axis=1).sum())
        refused += int((~mask[:, n_env:]).all(axis=1).sum())
        before = run.buffer.size
        runner._step(run)
        stored = run.buffer.data["action"][before : run.buffer.size].numpy()
        rows = np.arange(run.env.n)
        assert mask[rows, stored].all()
        next_mask = run.buffer.data["next_mask"][before : run.buffer.size].numpy()
        assert np.array_equal(next_mask, _expected_mask(runner, run))
    assert offered > 0 and refused > 0  # both kinds of state were met: the checks can fail


QUANTUM_CASES = [
    (ROOT / "configs" / "deep" / "nav_dqn.yaml", ["env.kwargs.headings=4"], 0.1),  # 2 qubits
    (ROOT / "configs" / "deep" / "nav_dqn.yaml", ["env.kwargs.headings=32"], 0.001),  # 5 qubits
    (None, ["agent.kind=dqn"], 0.01),  # Example 1: 4 moves + 2 ε-actions until a jump (3, then 2 qubits)
]


@pytest.mark.parametrize("path, overrides, noise", QUANTUM_CASES, ids=["nav4", "nav32", "grid-eps"])
def test_quantum_selection_in_batch_follows_the_exact_table(path, overrides, noise, monkeypatch):
    """DQN acting through the quantum selector: per availability pattern (``M`` actions
    available), chi-square of the chosen actions against the exact Grover-with-noise
    distribution over those ``M`` (argmax at action 1); unavailable actions never."""
    from scipy import stats

    from deepqsq.quantum.distribution import action_table

    config = load_config(
        path,
        [
            *TINY,
            *overrides,
            "dqn.n_envs=64",
            "dqn.learning_starts=1000000000",
            "agent.counterfactual=false",  # one stored transition per selection
        ]
        + ["explore.kind=quantum", "explore.schedule=constant", f"explore.start={noise}", "quantum.resolution=0.0005"],
    )
    runner = prepare(config).runner
    run = runner.state[0]
    n_act = run.product.n_actions
    scores = np.zeros((run.env.n, n_act))
    scores[:, 1] = 1.0
    monkeypatch.setattr(run, "q", lambda obs: scores)
    runner.begin_episode(1)
    groups: dict[tuple[bool, ...], list[int]] = {}
    for _ in range(40):
        mask = run.product.action_mask()
        if runner.model is not None:
            assert np.array_equal(mask, _expected_mask(runner, run))
        before = run.buffer.size
        runner._step(run)
        picks = run.buffer.data["action"][before : run.buffer.size].numpy()
        assert len(picks) == run.env.n
        for m, a in zip(mask, picks, strict=True):
            groups.setdefault(tuple(m), []).append(int(a))
    if path is None:  # both patterns, with enough picks each
        sizes = {sum(k): len(v) for k, v in groups.items()}
        assert sorted(sum(k) for k, v in groups.items() if len(v) >= 200) == [4, 6], sizes
    else:
        assert list(groups) == [(True,) * n_act]  # no ε-actions for this task: every heading is available
    for pattern, chosen in groups.items():
        if len(chosen) < 200:
            continue
        avail = np.flatnonzero(pattern)
        counts = np.bincount(chosen, minlength=n_act)
        assert counts[~np.array(pattern)].sum() == 0, pattern
        counts = counts[avail]
        expected = action_table(len(avail), noise, noise)[int(np.searchsorted(avail, 1))]  # P(action | marked)
        keep = expected * len(chosen) >= 5
        obs = np.append(counts[keep], counts[~keep].sum())
        exp = np.append(expected[keep], expected[~keep].sum()) * len(chosen)
        assert stats.chisquare(obs[exp > 0], exp[exp > 0]).pvalue > 1e-3, pattern
        assert np.argmax(expected) == np.searchsorted(avail, 1) and np.argmax(counts) == np.searchsorted(avail, 1)


def test_transition_network_recovers_the_grid_law():
    from deepqsq.product.batch_env import ModelBatchEnv
    from envs.grid.env import GridWorldEnv, grid_features

    env = GridWorldEnv(". . . . .\n. . . . .\n. . . . .\n. . . . .\n. . . . .", "sideways", 0.8)
    _, table = grid_features(env.layout, env.cells, "rowcol")
    benv = ModelBatchEnv(env.model, (), (), 4096, table, cells=env.cells)
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    net = CategoricalTransition(table.shape[1], 4, (64, 64))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(300):
        benv.state[:] = rng.integers(0, env.model.n_states, benv.n)
        s0 = benv.state.copy()
        a = rng.integers(0, 4, benv.n)
        benv.step(a, np.arange(benv.n), rng)
        cls = torch.as_tensor(benv.displacement_class(s0, benv.state))
        loss = torch.nn.functional.cross_entropy(net.logits(torch.as_tensor(table[s0]), torch.as_tensor(a)), cls)
        opt.zero_grad()
        loss.backward()
        opt.step()
    centre = env.state_of_cell(2, 2)
    with torch.no_grad():
        probs = net(torch.as_tensor(table[[centre] * 4]), torch.arange(4)).detach().numpy()
    # Classes: stay, up, down, left, right. Moving up from the centre: 0.8 up, 0.1 left, 0.1 right.
    assert probs[0] == pytest.approx([0.0, 0.8, 0.0, 0.1, 0.1], abs=0.04)
    assert probs[3] == pytest.approx([0.0, 0.1, 0.1, 0.0, 0.8], abs=0.04)
    corner = env.state_of_cell(0, 0)
    with torch.no_grad():
        up = net(torch.as_tensor(table[[corner]]), torch.tensor([0])).detach().numpy()[0]
    assert up == pytest.approx([0.9, 0.0, 0.0, 0.0, 0.1], abs=0.05)  # blocked up and left: stay


def test_mixture_network_learns_a_displacement():
    torch.manual_seed(0)
    net = MixtureTransition(2, 2, (32, 32), components=2)
    # lr 1e-2 without decay oscillated on one CPU (AMD EPYC, 2 threads) and missed the
    # tolerance; a cosine-decayed 3e-3 converges on seeds 0-4 with 1 or 2 threads.
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, 600)
    x = torch.rand(2048, 2)
    a = torch.randint(0, 2, (2048,))
    delta = torch.where(a[:, None] == 0, torch.tensor([0.04, 0.0]), torch.tensor([0.0, -0.04])) + 0.01 * torch.randn(
        2048, 2
    )
    for _ in range(600):
        loss = net.nll(x, a, delta)
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
    with torch.no_grad():
        samples = net.sample(x[:4], torch.tensor([0, 0, 1, 1]), 4000, torch.Generator().manual_seed(1))
    mean = samples.mean(0)
    assert mean[:2, 0].tolist() == pytest.approx([0.04, 0.04], abs=0.006)
    assert mean[2:, 1].tolist() == pytest.approx([-0.04, -0.04], abs=0.006)
    assert samples[:, 0, 0].std() == pytest.approx(0.01, abs=0.004)


def test_exact_evaluation_of_a_network_policy():
    config = load_config(None, ["agent.kind=dqn", *TINY])
    prep = prepare(config)
    runner = prep.runner
    net = runner.state[0].dqn.q
    with torch.no_grad():  # Q(x, a) = a: the greedy policy takes the highest available action
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.copy_(torch.arange(net.net[-1].out_features, dtype=torch.float32))
    product = build_product(prep.model, prep.task)
    policy = greedy_policy(runner, product)[0]
    mask = product.action_mask()
    expected = np.where(mask.any(1), np.argmax(np.where(mask, np.arange(mask.shape[1]), -1), axis=1), -1)
    chosen = np.where(policy.sum(1) > 0, policy.argmax(1), -1)
    assert (chosen == expected).all()
    assert policy_satisfaction(product, policy).probability == pytest.approx(
        policy_satisfaction(product, np.where(expected < 0, 0, expected)).probability
    )


@pytest.mark.parametrize("path", DEEP_CONFIGS, ids=[p.stem for p in DEEP_CONFIGS])
def test_every_deep_config_runs_with_a_tiny_budget(path, tmp_path):
    config = load_config(path, TINY)
    summary = train(config, tmp_path / "run", progress=False)
    assert summary["episodes_done"] == 3
    assert ("pmax" in summary) or ("monte_carlo" in summary)
    if "pmax" not in summary and config.safety.enabled:
        assert len(summary["safe_monte_carlo"]) == config.train.runs


def test_dqn_resume_equals_uninterrupted(tmp_path, monkeypatch):

    config = load_config(None, ["agent.kind=dqn", *TINY[:-1], "train.episodes=4", "train.plots=false"])
    full = train(config, tmp_path / "full", progress=False)
    blob = interrupt_then_checkpoint(monkeypatch, config, tmp_path / "cut", calls=5, chunk=15)
    resumed = train(config, tmp_path / "cut", progress=False, resume=blob)
    assert (tmp_path / "cut" / "metrics.csv").read_text() == (tmp_path / "full" / "metrics.csv").read_text()
    assert resumed["policy_satisfaction"] == full["policy_satisfaction"]


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--set", "dqn.device=cuda"], "no CUDA device"),
        (["--set", "dqn.hidden=[0, 8]"], "dqn.hidden"),
        (["--set", "dqn.lr=5"], "dqn.lr"),
        (
            [
                "--set",
                "env.id=deepqsq/GridWorld-v0",
                "--set",
                "env.kwargs.layout=S a",
                "--set",
                "task.formula=F a",
                "--set",
                "safety.mode=eq20",
            ],
            "safety.mode = eq20 is not used by agent.kind: dqn",
        ),
        (["--set", "agent.learning_rate=constant"], "agent.learning_rate = constant is not used"),
        (["--set", "safety.update=local"], "safety.update"),
        (["--set", "safety.model=counts"], "safety.model"),
    ],
)
def test_deep_bad_input(tmp_path, capsys, argv, fragment):
    from deepqsq.cli import main

    if fragment == "no CUDA device" and torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    code = main(["train", "--out", str(tmp_path / "o"), "--set", "agent.kind=dqn", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and fragment in err, err


def test_non_numeric_observations_are_rejected():
    import gymnasium as gym

    from deepqsq.errors import EnvError
    from deepqsq.product.batch_env import GymBatchEnv

    class TextEnv(gym.Env):
        observation_space = gym.spaces.Text(5)
        action_space = gym.spaces.Discrete(2)

    with pytest.raises(EnvError, match="not numeric"):
        GymBatchEnv([TextEnv()], (), (), lambda labels: 0)


def test_dqn_on_a_plain_gymnasium_env(tmp_path):
    """FrozenLake with a labelling wrapper: numeric one-hot observations, labels in info."""
    import gymnasium as gym

    from deepqsq.product import Task
    from deepqsq.product.batch_env import GymBatchEnv
    from deepqsq.product.vector import VectorProduct

    class Labelled(gym.Wrapper):
        def _labels(self, obs):
            return {"G": ("goal",), "H": ("hole",)}.get(self.unwrapped.desc.ravel()[int(obs)].decode(), ())

        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            return obs, dict(info, labels=self._labels(obs))

        def step(self, a):
            obs, r, term, trunc, info = self.env.step(a)
            return obs, r, term, trunc, dict(info, labels=self._labels(obs))

    envs = [Labelled(gym.make("FrozenLake-v1", is_slippery=False)) for _ in range(3)]
    task = Task("F goal & G !hole")
    benv = GymBatchEnv(envs, task.ldgba.aps, task.unsafe, task.ldgba.letter)
    prod = VectorProduct(benv, task)
    rng = np.random.default_rng(0)
    prod.reset(np.arange(3), rng)
    assert prod.observe().shape == (3, 16 + task.ldgba.n_states + task.ldgba.n_sets)
    out = prod.step(np.array([1, 1, 2]), np.ones(3, dtype=bool), rng)
    assert out.valid.all()


BYO_MODULE = '''
import gymnasium as gym


class LabelledLake(gym.Wrapper):
    """FrozenLake 3x3 (not slippery, one hole) with goal/hole labels in info."""

    label_names = ("goal", "hole")

    def __init__(self):
        super().__init__(gym.make("FrozenLake-v1", desc=["SFF", "FHF", "FFG"], is_slippery=False))

    def _labels(self, obs):
        return {"G": ("goal",), "H": ("hole",)}.get(self.unwrapped.desc.ravel()[int(obs)].decode(), ())

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        return obs, dict(info, labels=self._labels(obs))

    def step(self, a):
        obs, r, term, trunc, info = self.env.step(a)
        return obs, r, term, trunc, dict(info, labels=self._labels(obs))


gym.register("byo/LabelledLake-v0", entry_point=LabelledLake)
'''


def test_bring_your_own_gymnasium_env_through_the_cli(tmp_path, monkeypatch, capsys):
    """A user module registers an env; ``module:id`` imports it; DQN learns the task."""
    from deepqsq.cli import main

    (tmp_path / "byo_lake.py").write_text(BYO_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = [
        "train",
        "--out",
        str(tmp_path / "run"),
        "--set",
        "env.id=byo_lake:byo/LabelledLake-v0",
        "--set",
        "task.formula=F goal & G !hole",
        "--set",
        "task.r_F=0.9",  # gamma_B = 0.9: the accepting loop's value converges in tens of target updates
        "--set",
        "agent.kind=dqn",
        "--set",
        "safety.enabled=false",
        "--set",
        "dqn.n_envs=8",
        "--set",
        "dqn.learning_starts=200",
        "--set",
        "dqn.target_update_interval=25",
        "--set",
        "explore.schedule=linear",
        "--set",
        "explore.end=0.05",
        "--set",
        "explore.decay_episodes=30",
        "--set",
        "train.episodes=40",
        "--set",
        "train.steps_per_episode=30",
        "--set",
        "train.plots=false",
        "--set",
        "train.runs=1",
        "--quiet",
    ]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    (mc,) = summary["monte_carlo"]
    # The goal is terminal: the run stutters there, so the greedy policy completes rounds
    # (4 moves to the goal) and never enters the hole.
    assert mc["p_round_before_violation"]["estimate"] == 1.0
    assert mc["p_no_violation"]["estimate"] == 1.0

    # A proposition the env does not declare (label_names) is named before anything is written.
    bad = [a.replace("F goal & G !hole", "F lava") for a in argv]
    bad[2] = str(tmp_path / "bad")
    assert main(bad) == 2
    assert "lava" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_unknown_module_is_named(tmp_path, capsys):
    from deepqsq.cli import main

    code = main(["train", "--out", str(tmp_path / "o"), "--set", "env.id=no_such_mod:x/Y-v0", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "no_such_mod" in err and err.count("\n") == 1


def test_monte_carlo_acts_by_q_plus_beta_qs_when_asked(monkeypatch):
    """Without an exact model the safe greedy policy is rolled out with the learned
    ``Q_s``: a safety network that strongly prefers one heading makes the rollouts take
    it, while ``argmax Q`` takes the network's own best heading.
    """
    from deepqsq.product.vector import VectorProduct

    config = load_config(DEEP_CONFIGS[[p.stem for p in DEEP_CONFIGS].index("nav_dqn_safe")], TINY)
    runner = prepare(config).runner
    run = runner.state[0]
    n_env_actions = run.env.n_actions
    net = run.dqn.q
    with torch.no_grad():  # Q(x, a) = a: argmax Q is the last heading
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.copy_(torch.arange(net.net[-1].out_features, dtype=torch.float32))
    preferred = 2

    def values(env=None, generator=None):
        qs = np.zeros((env.n, n_env_actions))
        qs[:, preferred] = 1e6
        return qs, np.zeros(env.n)

    monkeypatch.setattr(run.safety, "values", values)
    taken = []
    original = VectorProduct.step

    def record(self, actions, active, rng):
        taken.append(actions.copy())
        return original(self, actions, active, rng)

    monkeypatch.setattr(VectorProduct, "step", record)
    monte_carlo(runner, episodes=20, horizon=5, safe=True)
    assert (np.concatenate(taken) == preferred).all()
    taken.clear()
    monte_carlo(runner, episodes=20, horizon=5, safe=False)
    assert (np.concatenate(taken) == net.net[-1].out_features - 1).all()


def test_dueling_network_is_value_plus_centred_advantages():
    from deepqsq.deep.networks import DuelingQ

    torch.manual_seed(0)
    net = DuelingQ(6, [16, 8], 5)
    x = torch.randn(7, 6)
    h = net.body(x)
    v, a = net.value(h), net.advantage(h)
    q = net(x)
    assert torch.allclose(q, v + a - a.mean(dim=1, keepdim=True), atol=1e-6)
    assert torch.allclose(q.mean(dim=1, keepdim=True), v, atol=1e-6)  # the advantages average to 0
    assert (q.argmax(dim=1) == a.argmax(dim=1)).all()
    assert [m.out_features for m in net.body.modules() if isinstance(m, torch.nn.Linear)] == [16, 8]


def test_dqn_dueling_key_builds_and_trains_a_dueling_network(tmp_path):
    from deepqsq.deep.networks import DuelingQ

    config = load_config(ROOT / "configs" / "deep" / "grid20_dqn.yaml", [*TINY, "dqn.dueling=true"])
    runner = prepare(config).runner
    assert isinstance(runner.state[0].dqn.q, DuelingQ)
    before = [p.detach().clone() for p in runner.state[0].dqn.q.parameters()]
    runner.begin_episode(1)
    runner.advance(40)
    after = list(runner.state[0].dqn.q.parameters())
    assert any(not torch.equal(b, a) for b, a in zip(before, after, strict=True))  # it learned
