"""PPO over the product: config validation, GAE by hand, the explorer, training,
resume, and (slow) learning on the 20 x 20 grid and the navigation world."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import interrupt_then_checkpoint

from deepqsq.config import load_config
from deepqsq.errors import ConfigError
from deepqsq.training.run import train

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "agent.kind=ppo",
    "train.runs=1",
    "train.episodes=4",
    "train.steps_per_episode=30",
    "ppo.n_envs=4",
    "ppo.rollout_steps=16",
    "ppo.minibatch_size=16",
    "train.plots=false",
]


# ------------------------------------------------------------------ config
@pytest.mark.parametrize(
    "overrides, message",
    [
        (["ppo.clips=0.1"], "unknown key ppo.clips (did you mean ppo.clip?)"),
        (["ppo.epochs=two"], "ppo.epochs = 'two' must be an integer"),
        (["ppo.clip=1.5"], "ppo.clip = 1.5 must lie in (0, 1)"),
        (["ppo.gae_lambda=-0.1"], "ppo.gae_lambda = -0.1 must lie in [0, 1]"),
        (["ppo.value_coef=0"], "ppo.value_coef = 0.0 must be positive"),
        (["ppo.hidden=[]"], "ppo.hidden needs at least one layer"),
        (["ppo.device=tpu"], "ppo.device = 'tpu'; choose one of cpu, cuda, auto"),
        (["ppo.automaton_starts=1.5"], "ppo.automaton_starts = 1.5 must lie in [0, 1]"),
        (["ppo.value_gain=0"], "ppo.value_gain = 0.0 must lie in (0, 10]"),
        (
            ["ppo.rollout_steps=4", "ppo.n_envs=2", "ppo.minibatch_size=16"],
            "ppo.minibatch_size = 16 is more than a rollout holds (ppo.rollout_steps x ppo.n_envs = 8)",
        ),
        (["agent.kind=ppo", "agent.counterfactual=true"], "agent.counterfactual = True is not used by agent.kind: ppo"),
        (["agent.kind=ppo", "explore.kind=boltzmann"], "explore.kind = boltzmann is not used by agent.kind: ppo"),
        (["agent.kind=ppo", "agent.alpha=0.5"], "agent.alpha = 0.5 is not used by agent.kind: ppo"),
        (["agent.kind=ppo", "bonus.kind=rnd"], "bonus.kind = rnd is not used by agent.kind: ppo"),
        (["agent.kind=ppo", "dqn.n_step=3"], None),  # the dqn section is not read, not refused
        (["agent.kind=ppo", "safety.network_lr=0.01"], None),  # learned safety values are read
        (["safety.network_lr=0.01"], "it applies to agent.kind: dqn or ppo"),
    ],
)
def test_config_errors_are_one_line_and_name_the_key(overrides, message):
    if message is None:
        load_config(None, overrides)
        return
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides)
    text = str(err.value)
    assert message in text
    assert "\n" not in text


def test_bad_ppo_key_through_the_cli_exits_2(capsys):
    from deepqsq.cli import main

    code = main(["train", "--set", "agent.kind=ppo", "--set", "ppo.epochs=0", "--out", "unused"])
    assert code == 2
    assert "ppo.epochs = 0 must be at least 1" in capsys.readouterr().err


# ------------------------------------------------------------------ GAE
def test_gae_with_a_discount_per_step_matches_a_hand_computation():
    from deepqsq.ppo.rollout import gae

    # Two copies, four steps. Copy 0: accepting step at t=1 (discount r_F = 0.9, reward
    # 0.1), cut (truncated) after t=2, so t=2 bootstraps from next_value and t=3 starts
    # afresh. Copy 1: terminal at t=1 (no bootstrap), then a new trajectory.
    reward = torch.tensor([[0.0, 0.0], [0.1, 0.0], [0.0, 0.0], [0.1, 0.0]])
    discount = torch.tensor([[0.99, 0.99], [0.9, 0.99], [0.99, 0.99], [0.9, 0.99]])
    value = torch.tensor([[0.5, 0.2], [0.4, 0.3], [0.6, 0.1], [0.7, 0.2]])
    next_value = torch.tensor([[0.4, 0.3], [0.6, 0.9], [0.8, 0.2], [0.3, 0.5]])
    done = torch.tensor([[False, False], [False, True], [True, False], [False, False]])
    terminated = torch.tensor([[False, False], [False, True], [False, False], [False, False]])
    lam = 0.8
    # by hand, copy 0 (trajectory t=0..2 ends by a cut; t=3 alone)
    d00 = 0.0 + 0.99 * 0.4 - 0.5
    d01 = 0.1 + 0.9 * 0.6 - 0.4
    d02 = 0.0 + 0.99 * 0.8 - 0.6
    d03 = 0.1 + 0.9 * 0.3 - 0.7
    a02 = d02
    a01 = d01 + 0.9 * lam * a02
    a00 = d00 + 0.99 * lam * a01
    a03 = d03
    # copy 1 (t=0..1 ends terminal: no bootstrap at t=1; t=2..3 a new trajectory)
    d10 = 0.0 + 0.99 * 0.3 - 0.2
    d11 = 0.0 - 0.3
    d12 = 0.0 + 0.99 * 0.2 - 0.1
    d13 = 0.0 + 0.99 * 0.5 - 0.2
    a11 = d11
    a10 = d10 + 0.99 * lam * a11
    a13 = d13
    a12 = d12 + 0.99 * lam * a13
    expected = torch.tensor([[a00, a10], [a01, a11], [a02, a12], [a03, a13]])
    adv, target = gae(reward, discount, value, next_value, done, terminated, lam)
    assert torch.allclose(adv, expected, atol=1e-6)
    assert torch.allclose(target, expected + value, atol=1e-6)


# ------------------------------------------------------------------ explorer
def test_categorical_explorer_draws_the_masked_distribution_and_reports_its_probability():
    from deepqsq.explore.explorer import CategoricalExplorer, Explorer

    ex = CategoricalExplorer()
    assert isinstance(ex, Explorer) and ex.takes == "probabilities"
    probs = np.array([0.2, 0.5, 0.1, 0.2])
    mask = np.array([True, True, False, True])
    rng = np.random.default_rng(0)
    n = 200_000
    choice = ex.choose(np.tile(probs, (n, 1)), np.tile(mask, (n, 1)), rng.random((n, 1)))
    want = np.where(mask, probs, 0) / probs[mask].sum()
    freq = np.bincount(choice.actions, minlength=4) / n
    assert np.abs(freq - want).max() < 0.005
    assert np.allclose(choice.prob, want[choice.actions])
    # no action available: -1 with probability 0
    empty = ex.choose(np.ones((1, 3)), np.zeros((1, 3), dtype=bool), np.zeros((1, 1)))
    assert empty.actions[0] == -1 and empty.prob[0] == 0
    # a uniform at the top never lands on a masked action
    top = ex.choose(probs[None], mask[None], np.full((1, 1), np.nextafter(1.0, 0)))
    assert top.actions[0] == 3


# ------------------------------------------------------------------ training
def test_ppo_trains_through_deepqsq_train_and_is_evaluated_exactly(tmp_path):
    from deepqsq.api import train as api_train

    result = api_train(ROOT / "configs" / "deep" / "grid20_ppo.yaml", tmp_path / "run", overrides=TINY)
    summary = result.summary
    assert summary["episodes_done"] == 4
    assert "max_expected_rounds" in summary and "safe_horizon_metrics_mean" in summary
    assert (tmp_path / "run" / "metrics.csv").exists()
    # value_error and values_start_mean read the critic V_phi, not log-probabilities
    learner = result.learner
    run, model, auto = learner.state[0], learner.model, learner.task.automaton
    starts = model.start_states
    e = auto.next[auto.initial, model.letters(learner.task.ldgba.aps)][starts]
    with torch.no_grad():
        obs = torch.as_tensor(run.product.observe(e, run.env.table[starts]))
        v = run.critic(obs).squeeze(-1).double().numpy()
    assert summary["values_start_mean"][0] == pytest.approx(float(v @ model.initial[starts]), rel=1e-5)


def test_update_changes_the_policy_and_log_probs_are_normalised(tmp_path):
    from deepqsq.training.run import prepare

    config = load_config(ROOT / "configs" / "deep" / "grid20_ppo.yaml", TINY)
    runner = prepare(config).runner
    run = runner.state[0]
    runner.begin_episode(1)
    before = [p.detach().clone() for p in run.policy.parameters()]
    runner.advance(16)  # exactly one full rollout
    assert run.updates == 1 and run.rollout.t == 0
    assert any(not torch.equal(a, b) for a, b in zip(before, run.policy.parameters(), strict=True))
    s = np.arange(10)
    e = np.zeros(10, dtype=np.int64)
    logp = runner.q_values(0, s, e)
    assert np.allclose(np.exp(logp).sum(axis=1), 1.0, atol=1e-5)


def test_ppo_resume_equals_uninterrupted(tmp_path, monkeypatch):

    config = load_config(None, [*TINY, "train.episodes=4", "train.steps_per_episode=40"])
    full = train(config, tmp_path / "full", progress=False)
    blob = interrupt_then_checkpoint(monkeypatch, config, tmp_path / "cut", calls=5, chunk=15)
    resumed = train(config, tmp_path / "cut", progress=False, resume=blob)
    assert (tmp_path / "cut" / "metrics.csv").read_text() == (tmp_path / "full" / "metrics.csv").read_text()
    assert resumed["policy_satisfaction"] == full["policy_satisfaction"]


# ------------------------------------------------------- automaton starts, state heads
NAV_TINY = [
    "env.id=deepqsq/ContinuousNav-v0",
    "env.kwargs={start: null}",
    "task.formula=GF goal1 & GF goal2 & G !unsafe",
    "safety.enabled=false",
    *TINY,
]


def test_automaton_start_states_are_the_reachable_states_without_sinks():
    from deepqsq.ppo.run_state import automaton_start_states
    from deepqsq.product.task import Task

    task = Task("GF goal1 & GF goal2 & G !unsafe")
    auto = task.automaton
    # by hand from the transition table: the initial state, "goal1 seen" and "goal2
    # seen" (the frontier after each), and the violation sink, which is left out
    assert auto.n_states == 4 and auto.violation.tolist() == [False, False, False, True]
    assert automaton_start_states(task).tolist() == [0, 1, 2]


def test_automaton_starts_spread_the_training_starts_over_the_automaton():
    from deepqsq.training.run import prepare

    def start_states(share: float) -> np.ndarray:
        config = load_config(None, [*NAV_TINY, "ppo.n_envs=64", f"ppo.automaton_starts={share}"])
        run = prepare(config).runner.state[0]
        seen = []
        for _ in range(30):
            run.reset()
            seen.append(run.product.e.copy())
            ordinary = run.product.auto.next[run.product.auto.initial, run.env.letters()]
        return np.concatenate(seen), ordinary

    drawn, _ = start_states(1.0)
    counts = np.bincount(drawn, minlength=4)
    assert counts[3] == 0  # never in the violation sink
    assert (np.abs(counts[:3] / counts.sum() - 1 / 3) < 0.05).all(), counts  # about uniform (1,920 draws)
    half, _ = start_states(0.5)
    assert 0.25 < (half != 0).mean() < 0.42  # 1/2 drawn, 2/3 of those not the initial state
    plain, ordinary = start_states(0.0)
    assert (plain[-64:] == ordinary).all()  # the ordinary start delta(e0, L(s0))


def test_state_heads_keep_one_network_per_automaton_state():
    from deepqsq.ppo.policy import StateHeads

    torch.manual_seed(0)
    keys = torch.tensor([[1.0, 0.0, 1.0, 1.0], [1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 1.0, 1.0]])
    heads = StateHeads(2, keys, [8], 3, 1.0)
    f = torch.rand(6, 2)
    state = torch.tensor([0, 1, 2, 2, 1, 0])
    x = torch.cat([f, keys[state]], dim=1)
    out = heads(x)
    for row, k in enumerate(state.tolist()):  # each row is its own state's network on f alone
        assert torch.allclose(out[row], heads.nets[k](f[row : row + 1])[0])
    with torch.no_grad():
        heads.nets[1][0].weight.add_(1.0)
    again = heads(x)
    moved = state == 1
    assert torch.equal(again[~moved], out[~moved]) and not torch.allclose(again[moved], out[moved])
    out.sum().backward()  # gradients reach every network that had rows
    assert all(net[0].weight.grad is not None for net in heads.nets)


def test_ppo_with_state_heads_and_automaton_starts_trains_with_a_network_per_state(tmp_path):
    from deepqsq.training.run import prepare

    overrides = [*NAV_TINY, "ppo.state_heads=true", "ppo.automaton_starts=1.0"]
    summary = train(load_config(None, overrides), tmp_path / "run", progress=False)
    assert "monte_carlo_mean" in summary
    run = prepare(load_config(None, overrides)).runner.state[0]
    assert len(run.policy.net.nets) == 4 and len(run.critic.nets) == 4


# ------------------------------------------------------------------ Box actions
class PointLine(gym.Env):
    """A point on [0, 1] moved by a Box action in [-1, 1] (0.1 per unit, a little
    noise); ``goal`` beyond 0.85, ``hazard`` below 0.15; starts in [0.35, 0.65]; cut
    after 40 steps."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.x, self.t = 0.5, 0

    def _labels(self):
        return ("goal",) if self.x > 0.85 else ("hazard",) if self.x < 0.15 else ()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(0.35, 0.65)), 0
        return np.array([self.x], np.float32), {"labels": self._labels()}

    def step(self, action):
        a = float(np.clip(np.asarray(action).ravel()[0], -1, 1))
        self.x = float(np.clip(self.x + 0.1 * a + 0.01 * self.np_random.normal(), 0.0, 1.0))
        self.t += 1
        return np.array([self.x], np.float32), 0.0, False, self.t >= 40, {"labels": self._labels()}


def test_squashed_gaussian_log_prob_matches_an_independent_computation():
    from scipy.stats import norm

    from deepqsq.ppo.gaussian import MoveOrEpsilon

    torch.manual_seed(0)
    logits = torch.randn(5, 3, dtype=torch.float64)
    mask = torch.tensor([[True, True, True], [True, False, True], [True, True, False], [True] * 3, [True] * 3])
    loc = torch.randn(5, 2, dtype=torch.float64)
    scale = torch.rand(5, 2, dtype=torch.float64) + 0.3
    choice = torch.tensor([0, 2, 1, 0, 0], dtype=torch.float64)
    z = torch.tensor([[0.3, -1.2], [5.0, 5.0], [0.0, 0.0], [2.5, -0.7], [-3.0, 0.1]], dtype=torch.float64)
    dist = MoveOrEpsilon(logits, mask, loc, scale)
    got = dist.log_prob(torch.cat([choice.unsqueeze(-1), z], dim=-1)).numpy()
    for i in range(5):
        lg = logits[i].numpy().copy()
        m = mask[i].numpy()
        p = np.exp(lg[m] - lg[m].max())
        p = p / p.sum()
        logp_choice = np.log(dict(zip(np.flatnonzero(m), p, strict=True))[int(choice[i])])
        want = logp_choice
        if int(choice[i]) == 0:  # the density of a = tanh(z): N(z) / (1 - tanh(z)^2)
            zi = z[i].numpy()
            want += (norm.logpdf(zi, loc[i].numpy(), scale[i].numpy()) - np.log(1 - np.tanh(zi) ** 2)).sum()
        assert got[i] == pytest.approx(want, abs=1e-9)
    # entropy: categorical entropy plus P(move) times the Gaussian's
    probs = torch.softmax(logits.masked_fill(~mask, float("-inf")), -1)
    cat_h = -(probs * torch.log(probs.clamp_min(1e-300))).sum(-1)
    gauss_h = (0.5 * np.log(2 * np.pi * np.e) + torch.log(scale)).sum(-1)
    assert torch.allclose(dist.entropy(), cat_h + probs[:, 0] * gauss_h, atol=1e-9)


def test_box_product_env_has_a_dict_action_space_and_steps():
    import gymnasium as gym

    from deepqsq.product.env import ProductEnv

    env = ProductEnv(PointLine(), "F goal & G !hazard")
    assert isinstance(env.action_space, gym.spaces.Dict)
    assert env.action_space["epsilon"].n == 1 + env.n_eps
    env.reset(seed=0)
    x0 = env.unwrapped.x
    _, _, _, _, info = env.step({"env": np.array([1.0], np.float32), "epsilon": 0})
    assert env.unwrapped.x > x0 + 0.05 and info["action_mask"].shape == (1 + env.n_eps,)
    with pytest.raises(ValueError, match="mapping"):
        env.step(0)


def test_box_rollout_stores_the_log_prob_the_loss_recomputes(tmp_path):
    from deepqsq.training.run import prepare

    config = load_config(None, [*TINY, "safety.enabled=false", "env.id=pointline", "task.formula=F goal & G !hazard"])
    runner = prepare(config, env=PointLine()).runner
    run = runner.state[0]
    assert run.box and run.product.action_dim == 1
    runner.begin_episode(1)
    for _ in range(3):
        run.collect_step()
    data = {k: torch.as_tensor(v[: run.rollout.t]) for k, v in run.rollout.data.items()}
    obs = data["obs"].reshape(-1, data["obs"].shape[-1])
    action = torch.cat(
        [data["action"].reshape(-1, 1).double(), data["env_action"].reshape(-1, 1).double()], dim=-1
    ).float()
    td = {"observation": obs, "offset": data["offset"].reshape(obs.shape[0], -1)}
    with torch.no_grad():
        dist = run.actor.get_dist(
            __import__("tensordict").TensorDict(
                {**td, "mask": data["mask"].reshape(obs.shape[0], -1)}, batch_size=[obs.shape[0]]
            )
        )
        lp = dist.log_prob(action)
    assert torch.allclose(lp, data["log_prob"].reshape(-1), atol=1e-4)


@pytest.mark.slow
def test_box_gaussian_head_learns_to_reach_the_goal(tmp_path):
    from deepqsq.training.run import prepare

    torch.set_num_threads(1)
    config = load_config(
        None,
        [
            "agent.kind=ppo",
            "env.id=pointline",
            "task.formula=F goal & G !hazard",
            "task.r_F=0.9",
            "task.gamma_F=0.95",
            "safety.enabled=false",
            "train.runs=1",
            "train.episodes=40",
            "train.steps_per_episode=40",
            "train.seed=0",
            "train.plots=false",
            "ppo.n_envs=16",
            "ppo.rollout_steps=64",
            "ppo.minibatch_size=256",
            "ppo.lr=0.001",
        ],
    )
    summary = train(prepare(config, env=PointLine()), tmp_path / "run", progress=False)
    mc = summary["monte_carlo_mean"]
    # the untrained greedy policy (squashed mean near 0: it stays near its start) scores 0.0
    assert mc["p_round_before_violation"] >= 0.95, mc


def test_dqn_refuses_a_box_action_space_in_one_line():
    from deepqsq.training.run import prepare

    config = load_config(None, ["agent.kind=dqn", "safety.enabled=false", "task.formula=F goal & G !hazard"])
    with pytest.raises(ConfigError, match="Box action space: agent.kind: dqn needs discrete actions"):
        prepare(config, env=PointLine())


# ------------------------------------------------------------------ learning (slow)
@pytest.mark.slow
def test_ppo_learns_the_grid20_task(tmp_path):
    """grid20_ppo.yaml, seed 0: the policy PPO samples from (its mode: log pi + beta Q_s)
    completes at least 80% of the best possible expected rounds within 400 steps
    (a policy that has not learned completes about 0.03 of 18.8)."""
    torch.set_num_threads(1)
    config = load_config(ROOT / "configs" / "deep" / "grid20_ppo.yaml", ["train.seed=0", "train.plots=false"])
    summary = train(config, tmp_path / "run", progress=False)
    best = summary["max_expected_rounds"]
    got = summary["safe_horizon_metrics_mean"]["expected_rounds"]
    assert got >= 0.8 * best, (got, best)


@pytest.mark.slow
def test_ppo_learns_the_navigation_task(tmp_path):
    """nav_ppo.yaml, seed 0 (state heads, automaton starts, small initial critic,
    640,000 env steps): the greedy policy completes a round (both goals) before any
    violation in at least half of 1,000 Monte Carlo rollouts of 200 steps (measured
    0.616). Without state heads and automaton starts (the same budget otherwise) PPO
    completes no round (0.000); without the small initial critic seed 0 reached 0.72
    but seed 1 0.000 (docs/ppo.md)."""
    torch.set_num_threads(1)
    config = load_config(ROOT / "configs" / "deep" / "nav_ppo.yaml", ["train.seed=0", "train.plots=false"])
    summary = train(config, tmp_path / "run", progress=False)
    mc = summary["monte_carlo_mean"]
    assert mc["p_round_before_violation"] >= 0.5, mc
