"""Benchmark: deep-mode training speed against Stable-Baselines3, and the replay buffer.

Run: python scripts/bench/deep.py [--steps 60000] [--replay-iters 3000] [--replay-only]
[--chunk 25] [--threads N]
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
   500 vector steps, Adam at 5e-4, gradient norms clipped at 10 (SB3's default and
   the config's). deepqsq is timed with and without learned safety
   values (the safety networks add their own updates), and with counterfactual replay
   on top (more transitions stored per step). Exploration is ε-greedy with the
   same linear decay. The runs are interleaved: SB3 learns in one ``learn`` call and
   after every ``--chunk`` of its vector steps each deepqsq run advances as many, so
   a change of the machine's load (other jobs on a shared machine) hits all of them
   alike; the load average before and after is printed.
3. The per-vector-step breakdown of deepqsq's Double DQN (a fourth, plain run with
   timers around its parts: env step, product step and network inputs, action
   selection with the acting forward pass, replay stores, and the update: minibatch
   draw, gradient step, schedule) beside the same parts of SB3's DQN (the gymnasium
   env inside each ``ProductEnv``, the rest of ``DummyVecEnv.step``, ``predict``, the
   replay buffer's ``add`` and ``sample``, ``train``). Each part's time excludes the
   timed parts it calls; "other" is what no timer covers (loop, bookkeeping).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch
from timing import Clock, time_sb3_envs  # scripts/bench/timing.py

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


def deep_config(safety: bool, counterfactual: bool):
    """``configs/deep/grid20_dqn.yaml`` with the settings pinned to SB3's (hard target
    copies every 500 vector steps, Adam at 5e-4, learning from 1,000 env steps)."""
    return load_config(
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


class DeepTimed:
    """One deepqsq DQN run (one run, 16 envs, episodes of 400 vector steps) advanced a
    chunk at a time; its wall time summed over the chunks.

    With ``clock``, the run's parts are timed into it (:meth:`breakdown`); the timers
    cost about 15 wrapped calls per vector step, so this run is a little slower than an
    untimed one.
    """

    def __init__(self, steps: int, safety: bool, counterfactual: bool = False, clock: Clock | None = None) -> None:
        config = deep_config(safety, counterfactual)
        self.runner = prepare(config).runner
        self.runner.warm_up()
        self.n_envs = config.dqn.n_envs
        self.vector_steps = steps // self.n_envs
        self.done, self.episode, self.in_episode = 0, 0, 400
        self.seconds = 0.0
        self.clock = clock
        self._modules: list[tuple] = []
        if clock is not None:
            self._instrument(clock)

    def _instrument(self, clock: Clock) -> None:
        import deepqsq.deep.collect as collect
        import deepqsq.deep.runner as runner_mod

        run = self.runner.state[0]
        for obj, name, key in [
            (run.env, "step", "env"),
            (run.product, "step", "product"),
            (run.product, "observe", "product"),
            (run.product, "action_mask", "product"),
            (run, "scores", "selection"),
            (run, "q_intrinsic", "selection"),
            (run.buffer, "add", "replay store"),
            (run, "sample", "update: sample"),
            (run.dqn, "update", "update: Double DQN step"),
        ]:
            clock.patch(obj, name, key)
        if run.safety is not None:
            clock.patch(run.safety, "values", "selection")
            clock.patch(run.safety, "update", "update: safety networks")
        # module functions, swapped in only while this run advances
        self._modules = [
            (runner_mod, "collect_step", "other"),
            (runner_mod, "maybe_update", "update: schedule"),
            (collect, "select_batch", "selection"),
            (collect, "select_rows", "selection"),
            (collect, "eq25_scores", "selection"),
            (collect, "store_counterfactual", "replay store"),
        ]

    def advance(self, k: int) -> None:
        """Up to ``k`` more vector steps (episode boundaries included), timed."""
        swapped = [(m, n, getattr(m, n)) for m, n, _ in self._modules]
        for m, n, key in self._modules:
            setattr(m, n, self.clock.wrap(key, getattr(m, n)))
        try:
            t0 = time.perf_counter()
            k = min(k, self.vector_steps - self.done)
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
                if self.in_episode == 400 or self.done == self.vector_steps:
                    self.runner.end_episode()
            self.seconds += time.perf_counter() - t0
        finally:
            for m, n, f in swapped:
                setattr(m, n, f)

    def rate(self) -> float:
        """Env steps per second so far."""
        return self.done * self.n_envs / self.seconds


def sb3_model(clock: Clock | None = None):
    """SB3's DQN on the same product, network and schedule (``DummyVecEnv`` of
    :class:`deepqsq.product.ProductEnv` copies); with ``clock``, its parts timed."""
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
    if clock is not None:
        time_sb3_envs(clock, vec)
        clock.patch(model, "predict", "selection")
        clock.patch(model.replay_buffer, "add", "replay store")
        clock.patch(model.replay_buffer, "sample", "update: sample")
        clock.patch(model, "train", "update: DQN step")
    return model


def bench_training(steps: int, chunk: int) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Env steps per second of deepqsq's DQN (plain, with learned safety values, with
    counterfactual replay on top) and of SB3's DQN, ``steps`` env steps each, run
    interleaved: SB3 learns in one ``learn`` call, and after every ``chunk`` of its
    vector steps a callback advances each deepqsq run by ``chunk`` vector steps, so
    that all of them see the same machine load. Also a fourth deepqsq run (plain) with
    its parts timed, and SB3's parts.

    Returns:
        ``({name: env steps/s}, {name: {part: seconds per vector step}})``.

    """
    from stable_baselines3.common.callbacks import BaseCallback

    ours = {
        "plain": DeepTimed(steps, safety=False),
        "safe": DeepTimed(steps, safety=True),
        "cf": DeepTimed(steps, safety=True, counterfactual=True),
        "timed": DeepTimed(steps, safety=False, clock=Clock()),
    }
    sb3_clock = Clock()
    model = sb3_model(sb3_clock)

    class Interleave(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.away = 0.0

        def _on_step(self) -> bool:
            if self.n_calls % chunk == 0:
                t0 = time.perf_counter()
                for run in ours.values():
                    run.advance(chunk)
                self.away += time.perf_counter() - t0
            return True

    callback = Interleave()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=callback)
    sb3_seconds = time.perf_counter() - t0 - callback.away
    for run in ours.values():  # a remainder, if steps / 16 is not a multiple of chunk
        run.advance(run.vector_steps)
    rates = {name: run.rate() for name, run in ours.items()}
    rates["sb3"] = steps / sb3_seconds
    timed = ours["timed"]
    parts = {
        "deepqsq": _per_step(timed.clock.total, timed.seconds, timed.done),
        "sb3": _per_step(sb3_clock.total, sb3_seconds, steps // model.n_envs),
    }
    return rates, parts


def _per_step(total: dict[str, float], seconds: float, vector_steps: int) -> dict[str, float]:
    """Seconds per vector step of each part; ``other``: what no timer covered."""
    out = {k: v / vector_steps for k, v in total.items()}
    out["other"] = out.get("other", 0.0) + (seconds - sum(total.values())) / vector_steps
    out["total"] = seconds / vector_steps
    return out


PARTS = (
    "env",
    "product",
    "selection",
    "replay store",
    "update: sample",
    "update: Double DQN step",
    "update: DQN step",
    "update: schedule",
    "other",
    "total",
)


def print_breakdown(parts: dict[str, dict[str, float]]) -> None:
    ours, theirs = parts["deepqsq"], parts["sb3"]
    print("  per vector step (16 env steps), microseconds and share of the total:")
    print(f"    {'part':26s} {'deepqsq DQN':>18s} {'SB3 DQN':>18s}")
    for name in PARTS:
        if name not in ours and name not in theirs:
            continue
        cells = []
        for p in (ours, theirs):
            v = p.get(name)
            cells.append(f"{'-':>18s}" if v is None else f"{v * 1e6:9,.0f} ({v / p['total']:4.0%})")
        print(f"    {name:26s} {cells[0]:>18s} {cells[1]:>18s}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60_000, help="env steps per DQN timing")
    ap.add_argument("--replay-iters", type=int, default=3000, help="add+sample iterations per replay timing")
    ap.add_argument("--replay-only", action="store_true", help="time the replay buffers only")
    ap.add_argument("--chunk", type=int, default=25, help="vector steps per turn of each DQN run")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {os.cpu_count()} CPUs")
    ours, theirs, prio = bench_replay(args.replay_iters)
    print(f"replay (add 16 + sample 128): ring buffer {ours:,.0f} transitions/s, torchrl {theirs:,.0f}/s")
    print(f"  ratio ring / torchrl: {ours / theirs:.2f}")
    print(f"  ring buffer with priorities (full, 100,000): {prio:,.0f}/s, ratio to uniform {prio / ours:.2f}")
    if args.replay_only:
        return
    load0 = os.getloadavg()[0]
    rates, parts = bench_training(args.steps, args.chunk)
    load1 = os.getloadavg()[0]
    plain, safe, cf, sb3 = rates["plain"], rates["safe"], rates["cf"], rates["sb3"]
    print(
        f"DQN training, {args.steps:,} env steps each, 16 envs, 20 x 20 slippery grid product, "
        f"interleaved in chunks of {args.chunk} vector steps (load average {load0:.1f} before, {load1:.1f} after):"
    )
    print(f"  deepqsq (Double DQN)                      {plain:8,.0f} env steps/s")
    print(f"  deepqsq (Double DQN + learned safety)     {safe:8,.0f} env steps/s")
    print(f"  deepqsq (+ learned safety + counterfactual) {cf:6,.0f} env steps/s")
    print(f"  Stable-Baselines3 DQN                     {sb3:8,.0f} env steps/s")
    print(f"  ratio deepqsq / SB3: {plain / sb3:.2f} (with learned safety {safe / sb3:.2f})")
    print(f"  deepqsq (Double DQN) with its parts timed {rates['timed']:8,.0f} env steps/s")
    print_breakdown(parts)


if __name__ == "__main__":
    main()
