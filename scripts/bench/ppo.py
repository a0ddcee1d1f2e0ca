"""Benchmark: deepqsq's PPO against Stable-Baselines3's PPO on the 20 x 20 grid product.

Run: python scripts/bench/ppo.py [--steps 65536] [--rounds 8] [--threads 1]
(needs ``pip install stable-baselines3``: a benchmark-only dependency).

Both learn on the product of ``configs/deep/grid20_ppo.yaml`` (the 20 x 20 slippery
grid times ``GF goal1 & GF goal2 & G !unsafe``) with the same settings: 16
environments, 128 vector steps per rollout, 4 epochs, minibatches of 256, Adam at
1e-3, clip 0.2, GAE lambda 0.95, entropy 0.01, value coefficient 0.5, gradient norms
clipped at 0.5, and the same networks (separate policy and value MLPs of two tanh
layers of 64, orthogonal initialisation; deepqsq without ``ppo.cross_features``, which
SB3 does not have). SB3 steps a ``DummyVecEnv`` of
:class:`deepqsq.product.ProductEnv` copies (flattened observations, the same
features deepqsq feeds its network) with the constant discount ``gamma_F``; deepqsq
steps its batched product (:class:`deepqsq.product.vector.VectorProduct`) with the
product's own discount per step. deepqsq runs without learned safety values (SB3 has
none), and once more with them.

The runs alternate in ``--rounds`` chunks of ``--steps / --rounds`` env steps each
(SB3 ``learn(..., reset_num_timesteps=False)``, deepqsq ``advance``), so that a change
of the machine's load hits all of them alike; the load average before and after is
printed. Before them, collection alone (random actions) with torchrl's ``Collector``
over a ``SerialEnv`` of ``GymWrapper(ProductEnv)`` copies against deepqsq's batched
product, which PPO collects with because it is the faster. Then the time per vector
step of each one's parts (exclusive: a part's time leaves out the timed parts it calls):
the environment's own step, the product
(automaton step, observations, masks; SB3: the rest of ``DummyVecEnv.step``),
selection (policy forward pass and sampling), and the update (GAE, epochs).
"""

from __future__ import annotations

import argparse
import os
import time

import torch
from timing import Clock, time_sb3_envs  # scripts/bench/timing.py

from deepqsq.config import load_config
from deepqsq.training.run import prepare

CONFIG = "configs/deep/grid20_ppo.yaml"


class Ours:
    """deepqsq's PPO runner, advanced by vector steps in 400-step episodes."""

    def __init__(self, safety: bool, clock: Clock | None = None) -> None:
        overrides = [f"safety.enabled={str(safety).lower()}", "train.runs=1", "ppo.cross_features=false"]
        config = load_config(CONFIG, overrides)  # SB3's network has no cross features
        self.runner = prepare(config).runner
        self.runner.warm_up()
        self.n_envs = config.ppo.n_envs
        self.episode, self.in_episode, self.seconds, self.done = 0, 400, 0.0, 0
        self.clock = clock
        if clock is not None:
            import deepqsq.ppo.runner as runner_mod

            run = self.runner.state[0]
            clock.patch(run.env, "step", "env")
            for name in ("step", "observe", "action_mask"):
                clock.patch(run.product, name, "product")
            for name in ("_forward", "offset"):
                clock.patch(run, name, "selection")
            clock.patch(run.explorer, "choose", "selection")
            clock.patch(run.rollout, "add", "rollout store")
            runner_mod.update = clock.wrap("update", runner_mod.update)

    def advance(self, k: int) -> None:
        t0 = time.perf_counter()
        while k > 0:
            if self.in_episode == 400:
                self.episode += 1
                self.runner.begin_episode(self.episode)
                self.in_episode = 0
            j = min(k, 400 - self.in_episode)
            self.runner.advance(j)
            self.in_episode += j
            self.done += j
            k -= j
            if self.in_episode == 400:
                self.runner.end_episode()
        self.seconds += time.perf_counter() - t0


def sb3_model(clock: Clock | None = None):
    """SB3's PPO on the same product, networks and settings."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    import envs  # noqa: F401
    from deepqsq.product import ProductEnv

    config = load_config(CONFIG, [])
    p = config.ppo

    def make():
        base = gym.make(config.env.id, **config.env.kwargs, max_episode_steps=400)
        return ProductEnv(base, config.task.formula, flatten=True, r_F=config.task.r_F, gamma_F=config.task.gamma_F)

    vec = DummyVecEnv([make for _ in range(p.n_envs)])
    model = PPO(
        "MlpPolicy",
        vec,
        learning_rate=p.lr,
        n_steps=p.rollout_steps,
        batch_size=p.minibatch_size,
        n_epochs=p.epochs,
        gamma=config.task.gamma_F,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip,
        ent_coef=p.entropy_coef,
        vf_coef=p.value_coef,
        max_grad_norm=p.max_grad_norm,
        policy_kwargs={"net_arch": {"pi": list(p.hidden), "vf": list(p.hidden)}, "activation_fn": torch.nn.Tanh},
        device="cpu",
        seed=0,
        verbose=0,
    )
    if clock is not None:
        time_sb3_envs(clock, vec)
        clock.patch(model.policy, "forward", "selection")
        clock.patch(model.rollout_buffer, "add", "rollout store")
        clock.patch(model, "train", "update")
    return model


def bench_collectors(vector_steps: int = 512) -> tuple[float, float]:
    """Env steps per second of collection alone with uniformly random available
    actions: torchrl's ``Collector`` over a ``SerialEnv`` of 16
    ``GymWrapper(ProductEnv)`` copies, and deepqsq's batched product (what PPO
    collects with; the faster one, measured here)."""
    import gymnasium as gym
    from torchrl.collectors import Collector
    from torchrl.envs import GymWrapper, SerialEnv

    import envs  # noqa: F401
    from deepqsq.product import ProductEnv

    config = load_config(CONFIG, ["safety.enabled=false", "train.runs=1"])
    n = config.ppo.n_envs

    def make():
        base = gym.make(config.env.id, **config.env.kwargs, max_episode_steps=400)
        product = ProductEnv(base, config.task.formula, flatten=True, r_F=config.task.r_F, gamma_F=config.task.gamma_F)
        return GymWrapper(product)

    frames = n * vector_steps
    collector = Collector(SerialEnv(n, make), policy=None, frames_per_batch=n * 128, total_frames=frames)
    t0 = time.perf_counter()
    for _ in collector:
        pass
    theirs = frames / (time.perf_counter() - t0)
    collector.shutdown()
    run = prepare(config).runner.state[0]
    run.reset()
    rng = run.rng
    t0 = time.perf_counter()
    for _ in range(vector_steps):
        mask = run.product.action_mask()
        run.product.observe()
        cum = mask.cumsum(axis=1)
        pick = (rng.random(n) * cum[:, -1]).astype(int)
        run.product.step((cum <= pick[:, None]).sum(axis=1), run.active, rng)
    ours = frames / (time.perf_counter() - t0)
    return ours, theirs


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=65536, help="env steps per learner")
    ap.add_argument("--rounds", type=int, default=8, help="alternating chunks")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"load average before: {os.getloadavg()}")
    mine, theirs = bench_collectors()
    print(
        f"collection only, random actions, env steps/s: deepqsq batched product {mine:,.0f}, "
        f"torchrl Collector over SerialEnv {theirs:,.0f} ({mine / theirs:.1f}x)"
    )
    ours = Ours(safety=False)
    ours_safe = Ours(safety=True)
    sb3 = sb3_model()
    chunk = args.steps // args.rounds
    n_envs = ours.n_envs
    sb3_seconds = 0.0
    sb3.learn(n_envs * 128, reset_num_timesteps=True)  # warm-up rollout, not timed
    ours.advance(128)
    ours_safe.advance(128)
    ours.seconds = ours_safe.seconds = 0.0
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        sb3.learn(chunk, reset_num_timesteps=False)
        sb3_seconds += time.perf_counter() - t0
        ours.advance(chunk // n_envs)
        ours_safe.advance(chunk // n_envs)
    total = chunk * args.rounds
    rates = {
        "deepqsq PPO": total / ours.seconds,
        "deepqsq PPO + learned safety values": total / ours_safe.seconds,
        "SB3 PPO": total / sb3_seconds,
    }
    print(f"load average after: {os.getloadavg()}")
    print(f"\nenv steps per second ({total:,} env steps each, {args.threads} torch thread(s)):")
    for name, r in rates.items():
        print(f"  {name:40s} {r:10,.0f}   {r / rates['SB3 PPO']:.2f}x SB3")
    # per-part breakdown, one more (shorter) run of each with timers
    steps = max(args.steps // 4 // n_envs, 128)
    c_ours, c_sb3 = Clock(), Clock()
    timed = Ours(safety=False, clock=c_ours)
    timed.advance(steps)
    model = sb3_model(c_sb3)
    t0 = time.perf_counter()
    model.learn(steps * n_envs)
    sb3_wall = time.perf_counter() - t0
    print(f"\nper vector step ({n_envs} envs), microseconds, over {steps} vector steps:")
    parts = ["env", "product", "selection", "rollout store", "update"]
    print(f"  {'part':16s} {'deepqsq':>10s} {'SB3':>10s}")
    for wall, clock in ((timed.seconds, c_ours), (sb3_wall, c_sb3)):
        clock.total["other"] = wall - sum(clock.total.values())
    for part in [*parts, "other"]:
        a = c_ours.total.get(part, 0.0) / steps * 1e6
        b = c_sb3.total.get(part, 0.0) / steps * 1e6
        print(f"  {part:16s} {a:10.0f} {b:10.0f}")
    print(f"  {'total':16s} {timed.seconds / steps * 1e6:10.0f} {sb3_wall / steps * 1e6:10.0f}")


if __name__ == "__main__":
    main()
