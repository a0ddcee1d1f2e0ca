"""Benchmark: deep-mode training speed against Stable-Baselines3, and the replay buffer.

Run: python scripts/bench/deep.py [--steps 60000] [--replay-iters 3000] [--replay-only]
(needs ``pip install stable-baselines3``: a benchmark-only dependency).

Side by side in one run, on the same machine and thread settings:

1. Replay: deepqsq's ring buffer against torchrl's ``TensorDictReplayBuffer`` over a
   ``LazyTensorStorage`` with the same fields, a training-like workload (add 16
   transitions, sample 128) repeated; transitions per second of both and the ratio.
   Beside them the ring buffer with priorities (``dqn.prioritized``: the same workload
   plus the priorities of the 128 drawn written back) and its ratio to the uniform one.
2. Training: env steps per second of deepqsq's Double DQN (``agent.kind: dqn``)
   against SB3's ``DQN`` on the same environment (the 20 x 20 slippery grid of
   ``configs/deep/grid20_dqn.yaml`` times the task's product, with SB3 stepping
   :class:`deepqsq.product.ProductEnv` copies in a ``DummyVecEnv``), the same network
   (two hidden layers of 256, ReLU), batch size 128, 16 environments, one gradient
   step per vector step, learning starts at 1,000 transitions, target update every
   500 vector steps, Adam at 5e-4. deepqsq is timed with and without learned safety
   values (the safety networks add their own updates), and with counterfactual replay
   on top (more transitions stored per step). Exploration is ε-greedy with the
   same linear decay.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from deepqsq.config import load_config
from deepqsq.deep.replay import ReplayBuffer
from deepqsq.training.run import prepare

CONFIG = "configs/deep/grid20_dqn.yaml"


def bench_replay(iters: int, obs_dim: int = 449, n_actions: int = 6) -> tuple[float, float, float]:
    """Transitions per second (add 16 + sample 128 per iteration): ours, torchrl's, ours
    with priorities (and the drawn priorities written back)."""
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    rng = np.random.default_rng(0)
    m, batch, cap = 16, 128, 100_000
    fields = {
        "obs": rng.random((m, obs_dim), dtype=np.float32),
        "action": rng.integers(0, n_actions, m),
        "reward": rng.random(m, dtype=np.float32),
        "discount": rng.random(m, dtype=np.float32),
        "next_obs": rng.random((m, obs_dim), dtype=np.float32),
        "next_mask": np.ones((m, n_actions), dtype=bool),
        "terminal": np.zeros(m, dtype=bool),
        "env_move": np.ones(m, dtype=bool),
        "displacement": np.zeros((m, 2), dtype=np.float32),
        "disp_class": np.zeros(m, dtype=np.int64),
        "safe_next": np.ones(m, dtype=np.float32),
    }
    ours = ReplayBuffer(cap, obs_dim, n_actions)
    cpu = torch.device("cpu")
    for _ in range(200):  # warm: fill past one batch
        ours.add(**fields)
    t0 = time.perf_counter()
    for _ in range(iters):
        ours.add(**fields)
        ours.sample(batch, rng, cpu)
    t_ours = time.perf_counter() - t0

    prio = ReplayBuffer(cap, obs_dim, n_actions, priority_alpha=0.6)
    for _ in range(cap // m):  # full, as late in training
        prio.add(**fields)
    t0 = time.perf_counter()
    for _ in range(iters):
        prio.add(**fields)
        b = prio.sample(batch, rng, cpu, beta=0.5)
        prio.reprioritize(b.slot, rng.random(batch))
    t_prio = time.perf_counter() - t0

    theirs = TensorDictReplayBuffer(storage=LazyTensorStorage(cap), batch_size=batch)
    td = TensorDict({k: torch.as_tensor(v) for k, v in fields.items()}, batch_size=[m])
    for _ in range(200):
        theirs.extend(td.clone())
    t0 = time.perf_counter()
    for _ in range(iters):
        theirs.extend(td.clone())  # a fresh batch each step, as in training
        theirs.sample()
    t_theirs = time.perf_counter() - t0
    return iters * m / t_ours, iters * m / t_theirs, iters * m / t_prio


def bench_deepqsq(steps: int, safety: bool, counterfactual: bool = False) -> float:
    """Env steps per second of deepqsq's DQN runner (one run, 16 envs), with the
    settings pinned to SB3's (hard target copies every 500 vector steps, Adam at 5e-4).
    """
    config = load_config(
        CONFIG,
        [
            f"safety.enabled={str(safety).lower()}",
            f"agent.counterfactual={str(counterfactual).lower()}",
            "dqn.target_update=hard",
            "dqn.target_update_interval=500",
            "dqn.lr=0.0005",
            "dqn.buffer_size=100000",
            "train.runs=1",
            "train.steps_per_episode=400",
            "dqn.learning_starts=1000",
        ],
    )
    runner = prepare(config).runner
    runner.warm_up()
    n_envs = config.dqn.n_envs
    vector_steps = steps // n_envs
    t0 = time.perf_counter()
    done, episode = 0, 1
    while done < vector_steps:
        runner.begin_episode(episode)
        k = min(400, vector_steps - done)
        runner.advance(k)
        runner.end_episode()
        done += k
        episode += 1
    return vector_steps * n_envs / (time.perf_counter() - t0)


def bench_sb3(steps: int) -> float:
    """Env steps per second of SB3's DQN on the same product, network and schedule."""
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.vec_env import DummyVecEnv

    import envs  # noqa: F401
    from deepqsq.product import ProductEnv

    config = load_config(CONFIG, [])
    kwargs = config.env.kwargs
    formula = config.task.formula

    def make():
        base = gym.make(config.env.id, **kwargs, max_episode_steps=400)
        return ProductEnv(base, formula, flatten=True, r_F=config.task.r_F, gamma_F=config.task.gamma_F)

    vec = DummyVecEnv([make for _ in range(config.dqn.n_envs)])
    model = DQN(
        "MlpPolicy",
        vec,
        learning_rate=5e-4,
        buffer_size=100_000,
        learning_starts=1000,
        batch_size=128,
        gamma=config.task.r_F,
        train_freq=1,
        gradient_steps=1,
        target_update_interval=500 * config.dqn.n_envs,
        exploration_fraction=0.4,
        exploration_final_eps=0.05,
        policy_kwargs={"net_arch": [256, 256]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60_000, help="env steps per DQN timing")
    ap.add_argument("--replay-iters", type=int, default=3000, help="add+sample iterations per replay timing")
    ap.add_argument("--replay-only", action="store_true", help="time the replay buffers only")
    args = ap.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    ours, theirs, prio = bench_replay(args.replay_iters)
    print(f"replay (add 16 + sample 128): ring buffer {ours:,.0f} transitions/s, torchrl {theirs:,.0f}/s")
    print(f"  ratio ring / torchrl: {ours / theirs:.2f}")
    print(f"  ring buffer with priorities (full, 100,000): {prio:,.0f}/s, ratio to uniform {prio / ours:.2f}")
    if args.replay_only:
        return
    plain = bench_deepqsq(args.steps, safety=False)
    safe = bench_deepqsq(args.steps, safety=True)
    cf = bench_deepqsq(args.steps, safety=True, counterfactual=True)
    sb3 = bench_sb3(args.steps)
    print(f"DQN training, {args.steps:,} env steps, 16 envs, 20 x 20 slippery grid product:")
    print(f"  deepqsq (Double DQN)                      {plain:8,.0f} env steps/s")
    print(f"  deepqsq (Double DQN + learned safety)     {safe:8,.0f} env steps/s")
    print(f"  deepqsq (+ learned safety + counterfactual) {cf:6,.0f} env steps/s")
    print(f"  Stable-Baselines3 DQN                     {sb3:8,.0f} env steps/s")
    print(f"  ratio deepqsq / SB3: {plain / sb3:.2f} (with learned safety {safe / sb3:.2f})")


if __name__ == "__main__":
    main()
