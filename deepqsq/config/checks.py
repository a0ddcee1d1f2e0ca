"""The one primitive of configuration checks: :func:`need`.

Each section of the configuration tree (:mod:`deepqsq.config.schema`) validates its own
keys in ``__post_init__`` and declares its conflicts with other sections in
``check(config)``, which :class:`~deepqsq.config.schema.Config` calls once the tree is
built; a key that only some learners read is declared in
:data:`~deepqsq.config.schema.READ_BY`.
"""

from __future__ import annotations

import dataclasses

from deepqsq.errors import ConfigError


def need(ok: bool, key: str, what: str) -> None:
    """Raise a one-line :class:`~deepqsq.errors.ConfigError` ``"{key} {what}"`` unless ``ok``."""
    if not ok:
        raise ConfigError(f"{key} {what}")


def read_only_with(section: object, switch: str, keys: tuple[str, ...], name: str) -> None:
    """Refuse the keys of ``section`` that are read only when ``switch`` is set, if set
    without it (their defaults pass).
    """
    if getattr(section, switch):
        return
    defaults = {f.name: f.default for f in dataclasses.fields(section)}  # type: ignore[arg-type]
    for key in keys:
        value = getattr(section, key)
        need(
            value == defaults[key],
            f"{name}.{key}",
            f"= {value} is read only with {name}.{switch} (set it, or leave {name}.{key} out)",
        )
