"""The optimal reward per step of a reward-machine task, computed exactly.

The Reward Machines benchmark normalises each episode's reward per step by that of an
optimal policy run ε-greedily (the publishers estimated it from 1,000,000 episodes of
ε = 0.1, optimal for discount 0.9). On an environment with an exact model the same
number has a closed form: build the Markov chain of the ε-greedy policy over
(state, machine state) and sum ``P(the episode ends at step t with reward r) * r / t``
over ``t``, stepping the distribution forward until the mass still running is below
``tol``; what is left can add at most ``mass / (t + 1)`` (every remaining episode has
reward at most ``r_max`` and length over ``t``), which is returned as the bound.

The optimal policy comes from value iteration on the product with the machine's
rewards and discount ``gamma`` (to ``1e-13``); ties go to the action the published
code would pick (the highest index in its order up, right, down, left).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepqsq.models.mdp import ExplicitMDP
from deepqsq.tasks.reward_machine import RewardMachine

PUBLISHED_ORDER = {"up": 0, "right": 1, "down": 2, "left": 3}
"""The published action indices (ties go to the highest)."""


@dataclass(frozen=True)
class OptimalRPS:
    """The result of :func:`optimal_reward_per_step`.

    Attributes:
        value: ``E[r / l]`` over the episodes that ended within ``steps`` steps (a lower bound).
        bound: What the episodes still running after ``steps`` can add at most.
        steps: Steps summed.
        length: The optimal policy's own episode length from the start (no ε).

    """

    value: float
    bound: float
    steps: int
    length: int


def _chain(model: ExplicitMDP, rm: RewardMachine, fall_off_pays: bool):
    """Per (state, machine state) and action: successor index (-1 ended), reward, prob."""
    us = rm.states
    ui = {u: i for i, u in enumerate(us)}
    n_s, n_a, n_u = model.n_states, model.n_actions, len(us)
    rows = []  # (x, a, x1 or -1, reward, prob)
    for s, a, s1, p in zip(model.src, model.act, model.dst, model.prob, strict=True):
        for u in us:
            nxt, r, done = rm.step(u, model.labels[s1], fall_off_pays)
            x, x1 = int(s) * n_u + ui[u], -1 if done else int(s1) * n_u + ui[nxt]
            rows.append((x, int(a), x1, float(r), float(p)))
    arr = np.array(rows, dtype=np.float64)
    return arr, n_s * n_u, n_a, n_u, ui


def optimal_reward_per_step(
    model: ExplicitMDP,
    rm: RewardMachine,
    epsilon: float = 0.1,
    gamma: float = 0.9,
    fall_off_pays: bool = False,
    tol: float = 1e-13,
    max_steps: int = 1_000_000,
) -> OptimalRPS:
    """The exact mean reward per step of the ε-greedy optimal policy from the start.

    Args:
        model: The environment's exact model (labels of the state entered are read).
        rm: The task's machine, its propositions named as the model's.
        epsilon: The probability of a uniformly random action (any of them).
        gamma: The discount the optimal policy is optimal for.
        fall_off_pays: Reproduce the published code's reward for a step no edge matches
            (the reward of the state's edge into the terminal state; see docs/reward_machines.md).
        tol: Stop when the mass of the episodes still running is below this.
        max_steps: Stop after this many steps in any case.

    """
    arr, n_x, n_a, n_u, ui = _chain(model, rm, fall_off_pays)
    x, a, x1, r, p = (
        arr[:, 0].astype(np.int64),
        arr[:, 1].astype(np.int64),
        arr[:, 2].astype(np.int64),
        arr[:, 3],
        arr[:, 4],
    )
    live = x1 >= 0
    avail = model.available.repeat(n_u, axis=0)
    v = np.zeros(n_x)
    for _ in range(100_000):
        target = r + gamma * np.where(live, v[np.maximum(x1, 0)], 0.0)
        q = np.zeros((n_x, n_a))
        np.add.at(q, (x, a), p * target)
        q = np.where(avail, q, -np.inf)
        new = q.max(axis=1)
        new = np.where(np.isfinite(new), new, 0.0)
        if np.abs(new - v).max() < 1e-13:
            v = new
            break
        v = new
    order = np.array([PUBLISHED_ORDER.get(name, i) for i, name in enumerate(model.actions)])
    best = q >= q.max(axis=1, keepdims=True) - 1e-12
    policy = np.where(best, order[None, :], -1).argmax(axis=1)
    k = avail.sum(axis=1, keepdims=True)
    pi = np.where(avail, epsilon / np.maximum(k, 1), 0.0)
    pi[np.arange(n_x), policy] += 1.0 - epsilon
    w = pi[x, a] * p  # probability of each (x, a, x1) row given x
    s0 = int(np.argmax(model.initial))
    start = s0 * n_u + ui[rm.initial]
    dist = np.zeros(n_x)
    dist[start] = 1.0
    value, r_max = 0.0, max(float(r.max()), 0.0)
    t = 0
    while t < max_steps:
        t += 1
        flow = dist[x] * w
        value += float((flow * r)[~live].sum()) / t
        dist = np.zeros(n_x)
        np.add.at(dist, x1[live], flow[live])
        if dist.sum() < tol:
            break
    bound = float(dist.sum()) * r_max / (t + 1)
    return OptimalRPS(value=value, bound=bound, steps=t, length=_greedy_length(start, policy, x, a, x1, r, p))


def _greedy_length(start: int, policy: np.ndarray, x, a, x1, r, p) -> int:
    """Steps of the optimal policy alone from the start to a rewarded end (deterministic
    models; -1 if it never gets there within 100,000 steps).
    """
    here = start
    for t in range(1, 100_001):
        rows = np.flatnonzero((x == here) & (a == policy[here]))
        j = rows[np.argmax(p[rows])]
        if x1[j] < 0:
            return t if r[j] > 0 else -1
        here = int(x1[j])
    return -1
