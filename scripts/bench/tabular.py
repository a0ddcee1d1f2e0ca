"""Benchmark: the batched tabular learner against plain Python Algorithm 1.

Run: python scripts/bench/tabular.py [--steps 200000] [--runs 10] [--table1] [--first-run]

Both learn on the paper's slippery grid (Example 2) with safety values on
(ε = 1/episode, α = 1/Count, global safety update per episode, 4,000-step episodes)
and are timed side by side in one run. The reference below is a plain,
one-step-at-a-time Python implementation of Algorithm 1 kept here on purpose: lists
and dicts, no numpy on the hot path. ``--table1`` also times the paper's Table 1
protocol (Q-learning without and with safety values, 10 runs x 1,000 episodes x
4,000 steps each) through the batched learner. ``--first-run`` times the README's
quickstart (``deepqsq train configs/quickstart.yaml``) twice in fresh processes sharing an
empty numba cache directory: the first compiles the kernels, the second finds them cached.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from deepqsq.config import load_config
from deepqsq.product import Task
from deepqsq.training.run import prepare
from envs.grid.paper import PHI2, slippery_grid


class PlainAlgorithm1:
    """Algorithm 1 for one run, one step at a time, in plain Python."""

    def __init__(self, model, task: Task, seed: int, beta: float = 1.0, safety: bool = True) -> None:
        self.rng = random.Random(seed)
        auto = task.automaton
        self.n_env = model.n_actions
        self.n_eps = auto.n_eps
        self.succ = {}
        for s, a, d, p in zip(model.src.tolist(), model.act.tolist(), model.dst.tolist(), model.prob.tolist()):
            states, cum = self.succ.setdefault((s, a), ([], []))
            states.append(d)
            cum.append((cum[-1] if cum else 0.0) + p)
        self.available = [[a for a in range(model.n_actions) if model.available[s, a]] for s in range(model.n_states)]
        self.letters = model.letters(task.ldgba.aps).tolist()
        self.next = auto.next.tolist()
        self.accepting = auto.accepting.tolist()
        self.eps_next = auto.eps_next.tolist()
        self.unsafe = model.label_mask(task.unsafe).tolist()
        self.r_F, self.gamma_F = task.r_F, task.gamma_F
        self.start_cum = np.cumsum(model.initial).tolist()
        self.initial_e = auto.initial
        self.beta = beta
        self.safety = safety
        self.Q: dict[tuple[int, int], list[float]] = {}
        self.count: dict[tuple[int, int], list[int]] = {}
        self.u_s = [0.0] * model.n_states
        self.n_sas: dict[tuple[int, int], dict[int, int]] = {}
        self.q_s: dict[tuple[int, int], float] = {}
        self.episode = 0
        self.unsafe_visits = 0

    def actions(self, s: int, e: int) -> list[int]:
        return self.available[s] + [self.n_env + k for k in range(self.n_eps) if self.eps_next[e][k] >= 0]

    def q(self, x: tuple[int, int]) -> list[float]:
        row = self.Q.get(x)
        if row is None:
            row = self.Q[x] = [0.0] * (self.n_env + self.n_eps)
            self.count[x] = [0] * (self.n_env + self.n_eps)
        return row

    def evaluate_safety(self) -> None:  # Eq. 18-19, one-step Q_s, at each episode start
        for (s, a), succ in self.n_sas.items():
            n = sum(succ.values())
            self.q_s[(s, a)] = sum(c * self.u_s[d] for d, c in succ.items()) / n

    def run_episode(self, steps: int) -> None:
        self.episode += 1
        if self.safety:
            self.evaluate_safety()
        eps = 1.0 / self.episode
        u = self.rng.random()
        s = next(i for i, c in enumerate(self.start_cum) if u < c or i == len(self.start_cum) - 1)
        e = self.next[self.initial_e][self.letters[s]]
        self.u_s[s] = 0.0 if self.unsafe[s] else 1.0
        for _ in range(steps):
            x = (s, e)
            qx = self.q(x)
            acts = self.actions(s, e)
            if self.rng.random() < eps:
                a = acts[int(self.rng.random() * len(acts))]
            else:
                scores = []
                for b in acts:
                    safe = (self.q_s.get((s, b), 0.0) if b < self.n_env else self.u_s[s]) if self.safety else 0.0
                    scores.append(qx[b] + self.beta * safe)
                best = max(scores)
                ties = [b for b, v in zip(acts, scores) if v == best]
                a = ties[int(self.rng.random() * len(ties))]
            if a >= self.n_env:
                s1, e1, acc = s, self.eps_next[e][a - self.n_env], False
            else:
                states, cum = self.succ[(s, a)]
                v = self.rng.random()
                k = 0
                while k < len(cum) - 1 and v >= cum[k]:
                    k += 1
                s1 = states[k]
                letter = self.letters[s1]
                e1 = self.next[e][letter]
                acc = self.accepting[e][letter]
                row = self.n_sas.setdefault((s, a), {})
                row[s1] = row.get(s1, 0) + 1
                self.u_s[s1] = 0.0 if self.unsafe[s1] else 1.0
                if self.unsafe[s1]:
                    self.unsafe_visits += 1
            reward = 1.0 - self.r_F if acc else 0.0
            gamma = self.r_F if acc else self.gamma_F
            self.count[x][a] += 1
            alpha = 1.0 / self.count[x][a]
            q1 = self.q((s1, e1))
            target = reward + gamma * max(q1[b] for b in self.actions(s1, e1))
            qx[a] = (1 - alpha) * qx[a] + alpha * target
            s, e = s1, e1


def bench(steps: int, runs: int) -> None:
    env = slippery_grid().unwrapped
    task = Task(PHI2)
    episode = 4000
    episodes = max(1, steps // episode)
    ref = PlainAlgorithm1(env.model, task, seed=0)
    t0 = time.perf_counter()
    for _ in range(episodes):
        ref.run_episode(episode)
    plain = episodes * episode / (time.perf_counter() - t0)
    config = load_config(
        None, [f"train.runs={runs}", f"train.steps_per_episode={episode}", "env.id=deepqsq/SlipperyGrid-v0"]
    )
    runner = prepare(config).runner
    runner.begin_episode(1)
    runner.advance(10)  # compile (cached after the first use)
    t0 = time.perf_counter()
    for ep in range(1, episodes + 1):
        runner.begin_episode(ep)
        runner.advance(episode)
        runner.end_episode()
    batched = runs * episodes * episode / (time.perf_counter() - t0)
    print(f"slippery grid, safety values on, {episodes} episodes x {episode} steps per run")
    print(f"plain Python Algorithm 1 (1 run):  {plain:>12,.0f} env steps/s")
    print(f"batched learner ({runs} runs):       {batched:>12,.0f} env steps/s   ratio x{batched / plain:.0f}")


def table1() -> None:
    total = 0.0
    for safety in ("false", "true"):
        config = load_config(
            None,
            [
                "env.id=deepqsq/SlipperyGrid-v0",
                "train.runs=10",
                "train.episodes=1000",
                "train.steps_per_episode=4000",
                f"safety.enabled={safety}",
            ],
        )
        runner = prepare(config).runner
        t0 = time.perf_counter()
        unsafe = np.zeros(10, dtype=np.int64)
        for ep in range(1, 1001):
            runner.begin_episode(ep)
            runner.advance(4000)
            unsafe += runner.end_episode()["unsafe_visits"]
        dt = time.perf_counter() - t0
        total += dt
        print(
            f"Table 1 protocol, safety={safety}: 10 runs x 4M steps in {dt:.1f} s; "
            f"unsafe visits min {unsafe.min():,} max {unsafe.max():,}"
        )
    print(f"Table 1 protocol, both methods: {total:.1f} s")


def first_run() -> None:
    root = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        times = []
        for k in (1, 2):
            cmd = [sys.executable, "-m", "deepqsq", "train", str(root / "configs" / "quickstart.yaml")]
            cmd += ["--out", str(Path(tmp) / f"run{k}"), "--quiet"]
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t0)
    print(f"quickstart, empty numba cache (compiles):  {times[0]:6.1f} s wall")
    print(f"quickstart, kernels cached:                {times[1]:6.1f} s wall   ratio x{times[0] / times[1]:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000, help="env steps per run to time")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--table1", action="store_true", help="also time the paper's Table 1 protocol")
    ap.add_argument("--first-run", action="store_true", help="only time the quickstart with and without compiling")
    args = ap.parse_args()
    if args.first_run:
        first_run()
        return
    bench(args.steps, args.runs)
    if args.table1:
        table1()


if __name__ == "__main__":
    main()
