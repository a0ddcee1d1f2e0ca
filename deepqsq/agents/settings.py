"""From ``Model(env, task, **settings)`` to one validated :class:`~deepqsq.config.Config`.

A model class owns one section of the configuration tree (``agent`` for
:class:`~deepqsq.agents.QLearning`, ``dqn`` for :class:`~deepqsq.agents.DQN`, ``ppo`` for
:class:`~deepqsq.agents.PPO`). Its keyword arguments are, in this order of lookup:

* a section name with a mapping, merged into that section (``safety={"beta": 0.5}``);
* a key of the model's own section (``DQN(..., lr=1e-3, n_envs=4)``);
* a key of ``agent`` or ``train`` (``counterfactual=True``, ``steps_per_episode=400``).

Anything else is a :class:`~deepqsq.errors.ConfigError` naming the key, with a
did-you-mean; the result goes through the same validation as a YAML file
(:func:`deepqsq.config.from_dict`), so a model and ``deepqsq train`` accept exactly the
same settings.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from collections.abc import Mapping
from typing import Any

from deepqsq.config import Config, from_dict, load_config, to_dict
from deepqsq.errors import ConfigError

FLAT_SECTIONS = ("agent", "train")
"""Sections whose keys a model also takes directly, after its own section's."""


def section_names() -> tuple[str, ...]:
    """The sections of the configuration tree."""
    return tuple(f.name for f in dataclasses.fields(Config))


def section_keys(section: str) -> tuple[str, ...]:
    """The keys of one section."""
    kind = {f.name: f for f in dataclasses.fields(Config)}[section]
    default = kind.default_factory()  # type: ignore[misc]
    return tuple(f.name for f in dataclasses.fields(default))


def base_document(config: Config | str | os.PathLike | Mapping[str, Any] | None) -> dict[str, Any]:
    """A configuration document (sections of plain values) from a Config, a YAML path,
    a mapping, or None (all defaults: an empty document).
    """
    if config is None:
        return {}
    if isinstance(config, Config):
        return to_dict(config)
    if isinstance(config, Mapping):
        return {k: dict(v) if isinstance(v, Mapping) else v for k, v in config.items()}
    return to_dict(load_config(config))


def apply_settings(doc: dict[str, Any], own: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """``doc`` with the keyword ``settings`` of a model owning section ``own`` merged in.

    Raises:
        ConfigError: For a key no section takes (with the closest one).

    """
    sections = section_names()
    lookup = (own, *(s for s in FLAT_SECTIONS if s != own))
    flat = {key: s for s in reversed(lookup) for key in section_keys(s)}
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in doc.items()}
    for key, value in settings.items():
        if key in sections and isinstance(value, Mapping):
            out.setdefault(key, {}).update(value)
        elif key in flat:
            out.setdefault(flat[key], {})[key] = value
        else:
            known = sorted({*flat, *sections})
            close = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"unknown setting {key!r}{hint}: a model takes the keys of the {own!r}, "
                "'agent' and 'train' sections, or a section name with a mapping"
            )
    return out


def resolve(doc: dict[str, Any]) -> Config:
    """Validate a document exactly as a YAML file is validated."""
    return from_dict(doc)
