"""Monte Carlo evaluation of a model on its product: :func:`evaluate_policy`.

The numbers, defined once here and reused wherever a policy is scored by rollouts:

* **success rate**: episodes that complete a round (pass through every accepting set)
  before any violation: for a co-safe task (``F goal``) the task is then done, for
  ``F goal & G !hazard`` the goal is reached safely, for ``GF a & GF b`` both have been
  visited (the navigation results' "P(round before violation)");
* **violation rate**: episodes that reach the violation or a rejecting sink
  (``info["violated"]`` or ``info["rejected"]``);
* **accepting visits**: completed rounds per episode (``info["round_completed"]``:
  one per pass through every accepting set);
* **steps to success**: the environment steps of a successful episode up to its
  success (ε-moves do not count: they do not move the environment).

Rates come with Wilson 95 % intervals, means with normal 95 % intervals
(mean ± 1.96 s / √n). Episode ``i`` resets its product with ``seed + i``, so the
evaluation is reproducible and independent of training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from deepqsq.stats import wilson


@dataclass(frozen=True)
class Estimate:
    """An estimate with its 95 % interval."""

    estimate: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.estimate:.3f} [{self.low:.3f}, {self.high:.3f}]"


@dataclass(frozen=True)
class PolicyEvaluation:
    """What :func:`evaluate_policy` measured.

    Attributes:
        episodes: Episodes rolled out.
        max_steps: The product steps each episode was cut at.
        success_rate: See the module docstring.
        violation_rate: See the module docstring.
        accepting_visits: Completed rounds per episode.
        steps_to_success: Environment steps to success (None without successes).
        per_episode: Each episode's ``success``, ``violated``, ``rounds``,
            ``env_steps`` and ``steps_to_success`` (NaN without success), as arrays.

    """

    episodes: int
    max_steps: int
    success_rate: Estimate
    violation_rate: Estimate
    accepting_visits: Estimate
    steps_to_success: Estimate | None
    per_episode: dict[str, np.ndarray]

    def as_dict(self) -> dict[str, Any]:
        """Plain values (for JSON)."""

        def plain(x):
            return None if x is None else {"estimate": x.estimate, "low": x.low, "high": x.high}

        return {
            "episodes": self.episodes,
            "max_steps": self.max_steps,
            "success_rate": plain(self.success_rate),
            "violation_rate": plain(self.violation_rate),
            "accepting_visits": plain(self.accepting_visits),
            "steps_to_success": plain(self.steps_to_success),
        }


def _rate(hits: np.ndarray) -> Estimate:
    w = wilson(int(hits.sum()), len(hits))
    return Estimate(w["estimate"], w["low"], w["high"])


def _mean(x: np.ndarray) -> Estimate:
    m = float(np.mean(x))
    half = 1.96 * float(np.std(x, ddof=1)) / math.sqrt(len(x)) if len(x) > 1 else math.inf
    return Estimate(m, m - half, m + half)


def evaluate_policy(
    model,
    env=None,
    episodes: int = 100,
    seed: int = 0,
    deterministic: bool = True,
    max_steps: int | None = None,
    safe: bool | None = None,
    parallel: int = 16,
) -> PolicyEvaluation:
    """Roll the model's policy out in ``ProductEnv(env, model.task)``.

    Args:
        model: A :class:`~deepqsq.agents.base.Model`.
        env: The environment (a gymnasium env, or a :class:`~deepqsq.ProductEnv` of the
            model's task); None: a copy of the model's own.
        episodes: Episodes to roll out.
        seed: Episode ``i`` resets with ``seed + i``.
        deterministic: Greedy actions (else drawn as :meth:`Model.predict` draws them).
        max_steps: Product steps after which an episode is cut (None:
            ``train.steps_per_episode``); the environment's own time limit also ends it.
        safe: As in :meth:`Model.predict`.
        parallel: Episodes stepped side by side (one batched ``predict`` per step).

    Returns:
        The estimates (module docstring).

    """
    from deepqsq.product import ProductEnv
    from deepqsq.product.batch_env import copier

    if not isinstance(episodes, int) or episodes < 1:
        from deepqsq.errors import ConfigError

        raise ConfigError(f"episodes = {episodes!r} must be a positive integer")
    horizon = int(max_steps or model.config.train.steps_per_episode)
    base = model.env if env is None else env
    labeler = None
    if isinstance(base, ProductEnv):
        base, labeler = base.env, base.labeler
    make = copier(base)
    width = min(parallel, episodes)
    envs = [ProductEnv(make(), model.task, labeler=labeler) for _ in range(width)]
    rng = np.random.default_rng(seed)
    out = {k: np.zeros(episodes) for k in ("success", "violated", "rounds", "env_steps")}
    out["steps_to_success"] = np.full(episodes, np.nan)
    for start in range(0, episodes, width):
        ids = list(range(start, min(start + width, episodes)))
        obs, infos = zip(*(envs[j].reset(seed=seed + i) for j, i in enumerate(ids)), strict=True)
        obs, infos = list(obs), list(infos)
        live = np.ones(len(ids), dtype=bool)
        for j, i in enumerate(ids):
            _record(out, i, infos[j], 0)
        for _ in range(horizon):
            rows = np.flatnonzero(live)
            if not len(rows):
                break
            batch_obs = _stack([obs[j] for j in rows])
            batch_info = {"action_mask": np.stack([infos[j]["action_mask"] for j in rows])}
            if "state" in infos[rows[0]]:
                batch_info["state"] = np.array([infos[j]["state"] for j in rows])
            actions, _ = model.predict(batch_obs, batch_info, deterministic=deterministic, safe=safe, rng=rng)
            for k, j in enumerate(rows):
                i = ids[j]
                a = {key: v[k] for key, v in actions.items()} if isinstance(actions, dict) else int(actions[k])
                obs[j], _, term, trunc, infos[j] = envs[j].step(a)
                if not infos[j]["epsilon"] and infos[j]["action_valid"]:
                    out["env_steps"][i] += 1
                _record(out, i, infos[j], out["env_steps"][i])
                if term or trunc:
                    live[j] = False
    rounds = out["rounds"]
    succ = out["success"] > 0
    return PolicyEvaluation(
        episodes=episodes,
        max_steps=horizon,
        success_rate=_rate(succ),
        violation_rate=_rate(out["violated"] > 0),
        accepting_visits=_mean(rounds),
        steps_to_success=_mean(out["steps_to_success"][succ]) if succ.any() else None,
        per_episode={k: v.copy() for k, v in out.items()},
    )


def _record(out: dict[str, np.ndarray], i: int, info: dict[str, Any], env_steps) -> None:
    if info.get("round_completed"):
        out["rounds"][i] += 1
        if not out["success"][i] and not out["violated"][i]:
            out["success"][i] = 1
            out["steps_to_success"][i] = env_steps
    if info.get("violated") or info.get("rejected"):
        out["violated"][i] = 1


def _stack(items: list[Any]) -> Any:
    if isinstance(items[0], dict):
        return {k: np.stack([np.asarray(x[k]) for x in items]) for k in items[0]}
    return np.stack(items)
