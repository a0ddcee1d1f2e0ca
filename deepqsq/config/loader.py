"""Loading, overriding, validating and writing configurations.

* :func:`load_config` reads YAML (a mapping of sections), applies ``--set`` style
  overrides (``section.key=value``, the value parsed as YAML) and validates.
* Validation is strict: an unknown key, a value of the wrong type or out of range is
  a :class:`~deepqsq.errors.ConfigError` naming the dotted key (with a suggestion
  for misspelt keys). Each section checks its own keys and its conflicts with the
  others (:mod:`deepqsq.config.schema`); names of parts chosen from a registry
  (``explore.kind``) are checked when the run is prepared, where the registry is.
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


def from_dict(data: Any) -> Config:
    """Validate a parsed configuration document.

    Raises:
        ConfigError: Naming the first bad key.

    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"a configuration is a mapping of sections, got {type(data).__name__}")
    return _build(Config, data)  # each section checks itself, Config its sections' conflicts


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
