"""Loading, overriding, validating and writing configurations.

* :func:`load_config` reads YAML (a mapping of sections), applies ``--set`` style
  overrides (``section.key=value``, the value parsed as YAML) and validates.
* Validation is strict: an unknown key, a value of the wrong type or out of range is
  a :class:`~deepqsq.errors.ConfigError` naming the dotted key (with a suggestion
  for misspelt keys).
* :func:`to_dict` / :func:`dump_yaml` write the resolved configuration back, with
  each field's docstring as a comment.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import inspect
import os
import types
import typing
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import Any, Literal

from deepqsq.config.schema import Config
from deepqsq.errors import ConfigError


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string after each field)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    docs = {}
    for prev, node in zip(body, body[1:]):
        if (
            isinstance(prev, ast.AnnAssign)
            and isinstance(prev.target, ast.Name)
            and isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            docs[prev.target.id] = " ".join(node.value.value.split())
    return docs


def _type_name(tp: Any) -> str:
    if typing.get_origin(tp) is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Check ``value`` against the annotation ``tp``; return the stored value."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        errors = []
        for a in inner:
            try:
                return _coerce(value, a, key)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is Literal:
        if value not in args:
            raise ConfigError(f"{key} = {value!r}; choose one of {', '.join(str(a) for a in args)}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key} must be a mapping of keys, got {type(value).__name__}")
        return _build(tp, value, key + ".")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r} must be true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} = {value!r} must be an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r} must be a number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} = {value!r} must be a string")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {type(value).__name__}")
        elem = args[0]
        return tuple(_coerce(v, elem, f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key} must be a mapping, got {type(value).__name__}")
        return dict(value)
    raise TypeError(f"unsupported annotation {tp!r} for {key}")  # pragma: no cover


MOVED = {"dqn.counterfactual": "agent.counterfactual"}
"""Keys of earlier releases and where they live now."""


def _build(cls: type, data: dict[str, Any], prefix: str = "") -> Any:
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f" (did you mean {prefix}{close[0]}?)" if close else ""
            moved = MOVED.get(f"{prefix}{key}")
            if moved:
                raise ConfigError(f"{prefix}{key} has moved: use {moved}")
            raise ConfigError(f"unknown key {prefix}{key}{hint}")
    kwargs = {name: _coerce(data[name], hints[name], prefix + name) for name in names if name in data}
    return cls(**kwargs)


def _check_ranges(c: Config) -> None:
    def need(ok: bool, key: str, what: str) -> None:
        if not ok:
            raise ConfigError(f"{key} {what}")

    t = c.train
    need(t.runs >= 1, "train.runs", f"= {t.runs} must be at least 1")
    need(t.episodes >= 1, "train.episodes", f"= {t.episodes} must be at least 1")
    need(t.steps_per_episode >= 1, "train.steps_per_episode", f"= {t.steps_per_episode} must be at least 1")
    need(t.checkpoint_every >= 0, "train.checkpoint_every", f"= {t.checkpoint_every} must be 0 or more")
    need(t.eval_every >= 0, "train.eval_every", f"= {t.eval_every} must be 0 or more")
    need(t.max_episode_steps >= 0, "train.max_episode_steps", f"= {t.max_episode_steps} must be 0 or more")
    need(
        t.autoreset or not t.max_episode_steps,
        "train.max_episode_steps",
        f"= {t.max_episode_steps} cuts the episodes of train.autoreset; set train.autoreset=true",
    )
    need(t.eval_episodes >= 1, "train.eval_episodes", f"= {t.eval_episodes} must be at least 1")
    need(c.task.max_automaton_states >= 1, "task.max_automaton_states", "must be at least 1")
    need(0 < c.task.r_F < 1, "task.r_F", f"= {c.task.r_F} must lie in (0, 1)")
    need(0 < c.task.gamma_F <= 1, "task.gamma_F", f"= {c.task.gamma_F} must lie in (0, 1]")
    need(0 < c.agent.alpha <= 1, "agent.alpha", f"= {c.agent.alpha} must lie in (0, 1]")
    if c.agent.learning_rate == "power":
        need(c.agent.alpha > 0.5, "agent.alpha", f"= {c.agent.alpha} must lie in (0.5, 1] for learning_rate: power")
    e = c.explore
    need(e.start >= 0, "explore.start", f"= {e.start} must be 0 or more")
    need(e.end >= 0, "explore.end", f"= {e.end} must be 0 or more")
    need(e.decay_episodes >= 0, "explore.decay_episodes", f"= {e.decay_episodes} must be 0 or more")
    if e.kind in ("egreedy", "quantum"):
        what = "an ε" if e.kind == "egreedy" else "a noise probability"
        need(e.start <= 1, "explore.start", f"= {e.start} is {what} and must be at most 1")
        need(e.end <= 1, "explore.end", f"= {e.end} is {what} and must be at most 1")
    need(e.copy_spread >= 1, "explore.copy_spread", f"= {e.copy_spread} must be 1 or more")
    need(
        e.copy_spread == 1 or (e.kind == "egreedy" and c.agent.kind == "dqn"),
        "explore.copy_spread",
        f"= {e.copy_spread}: a per-copy ε ladder is for explore.kind egreedy with agent.kind dqn "
        "(set explore.copy_spread=1)",
    )
    need(
        e.copy_spread == 1 or c.agent.kind != "dqn" or c.dqn.n_envs > 1,
        "explore.copy_spread",
        f"= {e.copy_spread}: a ladder needs several copies (dqn.n_envs = 1); set explore.copy_spread=1",
    )
    qc = c.quantum
    if qc.p_meas is not None:
        need(0 <= qc.p_meas <= 1, "quantum.p_meas", f"= {qc.p_meas} must be a probability in [0, 1]")
    need(0 < qc.resolution <= 1, "quantum.resolution", f"= {qc.resolution} must lie in (0, 1]")
    if e.schedule == "exponential":
        need(e.start > 0 and e.end > 0, "explore.end", "must be positive for an exponential schedule")
    need(c.agent.planning_sweeps >= 0, "agent.planning_sweeps", f"= {c.agent.planning_sweeps} must be 0 or more")
    b = c.bonus
    need(b.scale >= 0, "bonus.scale", f"= {b.scale} must be 0 or more")
    need(0 <= b.gamma < 1, "bonus.gamma", f"= {b.gamma} must lie in [0, 1)")
    for kind, learner, other in (("count", "tabular", "rnd"), ("rnd", "dqn", "count")):
        need(
            b.kind != kind or c.agent.kind == learner,
            "bonus.kind",
            f"= {kind} is not used by agent.kind: {c.agent.kind} (it applies to agent.kind: {learner}; "
            f"this learner's bonus is bonus.kind: {other})",
        )
    s = c.safety
    need(s.beta >= 0, "safety.beta", f"= {s.beta} must be 0 or more")
    need(0.0 <= s.shield <= 1.0, "safety.shield", f"= {s.shield} must lie in [0, 1]")
    need(
        s.shield_confidence == 0.0 or 0.5 <= s.shield_confidence < 1.0,
        "safety.shield_confidence",
        f"= {s.shield_confidence} must be 0 (the estimate) or lie in [0.5, 1)",
    )
    need(
        s.shield_confidence == 0.0 or s.shield > 0.0,
        "safety.shield_confidence",
        f"= {s.shield_confidence} needs safety.shield above 0 (the shield is off)",
    )
    need(s.horizon >= 1, "safety.horizon", f"= {s.horizon} must be at least 1")
    need(0 < s.network_lr <= 1, "safety.network_lr", f"= {s.network_lr} must lie in (0, 1]")
    need(s.mixture_components >= 1, "safety.mixture_components", "must be at least 1")
    need(s.samples >= 1, "safety.samples", "must be at least 1")
    need(s.refresh_interval >= 1, "safety.refresh_interval", "must be at least 1")
    for h in s.network_hidden:
        need(1 <= h <= 4096, "safety.network_hidden", f"= {list(s.network_hidden)}: sizes must lie in [1, 4096]")
    _check_kind_keys(c)
    from deepqsq.ppo.config import check_ppo

    check_ppo(c)
    if c.benchmark.metric == "rm":
        need(
            c.train.autoreset,
            "benchmark.metric",
            "= rm reads the episode log of train.autoreset; set train.autoreset=true",
        )
        suite = (c.task.name or "").split("/")[0]
        need(
            suite in ("office", "craft", "water"),
            "benchmark.metric",
            f"= rm needs a task of the registry's office, craft or water suite (task.name), not {c.task.name!r}",
        )
        need(
            suite != "water" or c.benchmark.optimal == "best",
            "benchmark.optimal",
            f"= {c.benchmark.optimal}: the Water world has no model and no published constant; "
            "set benchmark.optimal=best",
        )
        need(
            suite == "water" or c.benchmark.optimal != "best",
            "benchmark.optimal",
            "= best is the Water world's normalisation; Office and Craft take exact or published",
        )
    d = c.dqn
    need(len(d.hidden) >= 1, "dqn.hidden", "needs at least one layer")
    for h in d.hidden:
        need(1 <= h <= 4096, "dqn.hidden", f"= {list(d.hidden)}: sizes must lie in [1, 4096]")
    need(0 < d.lr <= 1, "dqn.lr", f"= {d.lr} must lie in (0, 1]")
    need(d.lr_decay_steps >= 0, "dqn.lr_decay_steps", f"= {d.lr_decay_steps} must be 0 or more")
    need(
        d.lr_decay_steps == 0 or 0 < d.lr_end <= 1,
        "dqn.lr_end",
        f"= {d.lr_end} must lie in (0, 1] when dqn.lr_decay_steps is set",
    )
    need(
        d.lr_decay_steps > 0 or d.lr_end == type(d)().lr_end,
        "dqn.lr_end",
        f"= {d.lr_end} is read only with dqn.lr_decay_steps (set it, or leave dqn.lr_end out)",
    )
    need(d.lr_decay_start >= 0, "dqn.lr_decay_start", f"= {d.lr_decay_start} must be 0 or more")
    need(
        d.lr_decay_steps > 0 or d.lr_decay_start == 0,
        "dqn.lr_decay_start",
        f"= {d.lr_decay_start} is read only with dqn.lr_decay_steps (set it, or leave dqn.lr_decay_start out)",
    )
    need(1 <= d.ensemble <= 16, "dqn.ensemble", f"= {d.ensemble} must lie in [1, 16]")
    need(d.batch_size >= 1, "dqn.batch_size", f"= {d.batch_size} must be at least 1")
    need(d.buffer_size >= d.batch_size, "dqn.buffer_size", f"= {d.buffer_size} must be at least dqn.batch_size")
    need(d.learning_starts >= 0, "dqn.learning_starts", "must be 0 or more")
    need(d.train_freq >= 1, "dqn.train_freq", "must be at least 1")
    need(d.gradient_steps >= 1, "dqn.gradient_steps", "must be at least 1")
    need(d.target_update_interval >= 1, "dqn.target_update_interval", "must be at least 1")
    need(0 < d.tau <= 1, "dqn.tau", f"= {d.tau} must lie in (0, 1]")
    need(d.huber_delta > 0, "dqn.huber_delta", "must be positive")
    need(d.grad_clip >= 0, "dqn.grad_clip", "must be 0 or more")
    need(d.n_envs >= 1, "dqn.n_envs", f"= {d.n_envs} must be at least 1")
    need(1 <= d.n_step <= 100, "dqn.n_step", f"= {d.n_step} must lie in [1, 100]")
    if c.agent.kind == "dqn" and d.n_step > 1:
        for ok, what in (
            (not c.safety.enabled, "learned safety values (set safety.enabled=false)"),
            (c.agent.planning_sweeps == 0, "planning (set agent.planning_sweeps=0)"),
            (c.bonus.kind != "rnd", "the novelty bonus (bonus.kind: rnd)"),
            (not c.task.shaping, "shaping (set task.shaping=false)"),
        ):
            need(ok, "dqn.n_step", f"= {d.n_step}: n-step transitions do not work with {what}; use dqn.n_step=1")
    need(0 < d.priority_alpha <= 1, "dqn.priority_alpha", f"= {d.priority_alpha} must lie in (0, 1]")
    need(0 <= d.priority_beta <= 1, "dqn.priority_beta", f"= {d.priority_beta} must lie in [0, 1]")
    need(d.priority_beta_steps >= 0, "dqn.priority_beta_steps", f"= {d.priority_beta_steps} must be 0 or more")
    need(
        not (c.agent.kind == "dqn" and d.prioritized and c.safety.enabled),
        "dqn.prioritized",
        "= true: learned safety values fit their transition network on the minibatch, and a batch "
        "drawn by priority over-samples surprising outcomes (set safety.enabled=false or dqn.prioritized=false)",
    )
    for key in ("priority_alpha", "priority_beta", "priority_beta_steps"):
        need(
            d.prioritized or getattr(d, key) == getattr(type(d)(), key),
            f"dqn.{key}",
            f"= {getattr(d, key)} is read only with dqn.prioritized (set it, or leave dqn.{key} out)",
        )
    need(d.elite_episodes >= 0, "dqn.elite_episodes", f"= {d.elite_episodes} must be 0 or more")
    need(0 < d.elite_fraction < 1, "dqn.elite_fraction", f"= {d.elite_fraction} must lie in (0, 1)")
    need(
        d.elite_episodes > 0 or d.elite_fraction == type(d)().elite_fraction,
        "dqn.elite_fraction",
        f"= {d.elite_fraction} is read only with dqn.elite_episodes (set it, or leave dqn.elite_fraction out)",
    )
    need(
        c.agent.kind != "dqn" or d.elite_episodes == 0 or d.return_bound,
        "dqn.elite_episodes",
        f"= {d.elite_episodes}: elite episodes are ranked and replayed with their return bounds; "
        "set dqn.return_bound=true or dqn.elite_episodes=0",
    )
    if c.agent.kind == "dqn" and d.return_bound:
        need(
            not c.task.shaping,
            "dqn.return_bound",
            "= true: shaping rewards can be negative, so a return cut short is no lower bound "
            "(set task.shaping=false or dqn.return_bound=false)",
        )
        need(
            not (c.train.autoreset and c.train.max_episode_steps == 0),
            "dqn.return_bound",
            "= true: with train.autoreset the bounds are written when an episode ends; "
            "set train.max_episode_steps so that every episode does",
        )


ONLY_FOR_KIND: dict[str, tuple[tuple[str, str, str], ...]] = {
    "tabular": (
        ("agent", "learning_rate", "the network learns with dqn.lr"),
        ("agent", "alpha", "the network learns with dqn.lr"),
        ("agent", "epsilon_actions", "the network learns ε-actions like the others"),
        ("agent", "q_init", "the network starts from its random initialisation"),
        ("safety", "mode", "learned safety values are one-step (Eq. 22-23)"),
        ("safety", "horizon", "learned safety values are one-step (Eq. 22-23)"),
        ("safety", "update", "learned safety values are updated with every minibatch"),
        ("safety", "shield", "the deep runner ranks actions by Q + beta Q_s only"),
        ("safety", "shield_confidence", "the deep runner has no shield"),
        ("safety", "noisy_labels", "learned safety values read the labels the environment reports"),
    ),
    "dqn ppo": (
        ("safety", "network_hidden", "tabular safety values come from transition counts"),
        ("safety", "network_lr", "tabular safety values come from transition counts"),
        ("safety", "mixture_components", "tabular safety values come from transition counts"),
        ("safety", "samples", "tabular safety values come from transition counts"),
        ("safety", "refresh_interval", "tabular safety values come from transition counts"),
        ("safety", "observed", "tabular safety values already use the observed statuses (Eq. 17)"),
    ),
}
"""Keys of shared sections that only some ``agent.kind`` read (the dictionary key: those
kinds, separated by spaces), with the reason the others do not: set to anything but the
default for another kind, they are refused (PPO's own refusals: :mod:`deepqsq.ppo.config`).
Whole sections of a component that is not selected (``dqn`` with the tabular agent,
``quantum`` without ``explore.kind: quantum``) are not read and not refused, so that a
comparison can switch components on one base file."""


def _check_kind_keys(c: Config) -> None:
    defaults = Config()
    for kinds, keys in ONLY_FOR_KIND.items():
        if c.agent.kind in kinds.split():
            continue
        for section, key, why in keys:
            value = getattr(getattr(c, section), key)
            if value != getattr(getattr(defaults, section), key):
                raise ConfigError(
                    f"{section}.{key} = {_show(value)} is not used by agent.kind: {c.agent.kind} ({why}); "
                    f"it applies to agent.kind: {' or '.join(kinds.split())}"
                )


def _show(value: Any) -> str:
    return str(list(value)) if isinstance(value, tuple) else str(value)


def from_dict(data: Any) -> Config:
    """Validate a parsed configuration document.

    Raises:
        ConfigError: Naming the first bad key.

    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"a configuration is a mapping of sections, got {type(data).__name__}")
    config = _build(Config, data)
    _check_ranges(config)
    return config


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"safety.beta=0.5"`` -> ``(["safety", "beta"], 0.5)`` (the value read as YAML)."""
    import yaml

    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"override {text!r} must look like section.key=value")
    path = key.split(".")
    if any(not p for p in path):
        raise ConfigError(f"override {text!r}: empty part in the key {key!r}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {key}: value {raw!r} is not valid YAML ({exc.problem})") from None
    return path, value


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Apply ``--set`` overrides to a configuration document (a deep copy)."""
    import copy

    out = copy.deepcopy(data or {})
    for text in overrides:
        path, value = parse_override(text)
        node = out
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                raise ConfigError(f"override {text!r}: {'.'.join(path[: i + 1])} is not a section")
            node = child
        node[path[-1]] = value
    return out


def read_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """Read a YAML configuration file.

    Raises:
        ConfigError: If it cannot be read or parsed, or is not a mapping.

    """
    import yaml

    from deepqsq.io import read_text

    p = Path(path)
    text = read_text(p, ConfigError)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a configuration is a mapping of sections")
    return data


def load_config(path: str | os.PathLike | None = None, overrides: Iterable[str] = ()) -> Config:
    """Read, override and validate a configuration (defaults when ``path`` is None)."""
    data = read_yaml(path) if path is not None else {}
    try:
        return from_dict(apply_overrides(data, overrides))
    except ConfigError as exc:
        if path is None:
            raise
        raise ConfigError(f"{path}: {exc}") from None


def to_dict(config: Any) -> dict[str, Any]:
    """Plain values (tuples as lists) for YAML or JSON."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(config)


def dump_yaml(config: Config, comments: bool = True) -> str:
    """The configuration as YAML, each key followed by its docstring as a comment."""
    import yaml

    lines = []
    for section in dataclasses.fields(config):
        value = getattr(config, section.name)
        lines.append(f"{section.name}:")
        docs = field_docs(type(value))
        for f in dataclasses.fields(value):
            text = yaml.safe_dump({f.name: to_dict(getattr(value, f.name))}, default_flow_style=True, width=1000)
            text = text.strip()
            if text.startswith("{") and text.endswith("}"):
                text = text[1:-1]
            doc = f"  # {docs[f.name]}" if comments and f.name in docs else ""
            lines.append(f"  {text}{doc}")
    return "\n".join(lines) + "\n"
