"""Comparison specs: a base config, variants (name plus overrides), runs per variant.

A spec is a YAML mapping::

    base: ../paper/example2_q.yaml      # a config, relative to the spec file
    runs: 10                            # runs per variant
    seed: 0                             # run k of every variant uses train.seed = seed + k
    set: [train.plots=false]            # overrides for every variant (optional)
    variants:
      - name: Q-learning
        set: [safety.enabled=false]
      - name: QSQ-learning
        set: [explore.kind=quantum]

Each variant's config is the base with the common overrides, then its own, then
``train.runs=1`` and ``train.seed=seed+k`` for run ``k``. Since every learner seeds run
``r`` of a multi-run config with ``train.seed + r`` (and a batch of runs gives the same
results as each run alone), run ``k`` of a variant is run ``k`` of the same config
trained with ``train.runs = runs``.

Everything is validated before anything runs: unknown keys of the spec or of a
variant, a bad run count, duplicate names, and every variant's config.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from deepqsq.errors import ConfigError

SPEC_KEYS = ("base", "runs", "seed", "set", "variants", "description")
VARIANT_KEYS = ("name", "set")
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class Variant:
    """One variant of a comparison."""

    name: str
    """Its name, as shown in tables and plots."""
    overrides: tuple[str, ...]
    """``--set``-style overrides applied after the spec's common ones."""

    @property
    def slug(self) -> str:
        """The directory name of the variant's runs."""
        return _SAFE.sub("-", self.name).strip("-").lower() or "variant"


@dataclass(frozen=True)
class Task:
    """One run of one variant: what a backend executes."""

    variant: str
    """The variant's name."""
    slug: str
    """The variant's directory name."""
    run: int
    """The run index ``k`` (``train.seed = seed + k``)."""
    config_yaml: str
    """The run's full resolved configuration (YAML), ``train.runs = 1``."""

    @property
    def key(self) -> str:
        """``slug/run-k``: where its results live inside the comparison directory."""
        return f"{self.slug}/run-{self.run}"


@dataclass(frozen=True)
class CompareSpec:
    """A validated comparison spec."""

    path: Path
    """The spec file."""
    base: Path | None
    """The base config (None: the built-in defaults)."""
    runs: int
    """Runs per variant."""
    seed: int
    """Seed of run 0; run ``k`` uses ``seed + k``."""
    overrides: tuple[str, ...]
    """Overrides for every variant."""
    variants: tuple[Variant, ...]
    """The variants, in the spec's order."""
    description: str = ""
    """Free text shown at the top of ``comparison.md``."""
    extra: tuple[str, ...] = ()
    """Overrides from the command line, applied after the variants' own."""

    def config_overrides(self, variant: Variant, run: int) -> list[str]:
        """All overrides of a variant's run ``k``, in order: the spec's, the variant's,
        the command line's, then ``train.runs=1`` and ``train.seed=seed+k``.
        """
        return [*self.overrides, *variant.overrides, *self.extra, "train.runs=1", f"train.seed={self.seed + run}"]

    def tasks(self) -> list[Task]:
        """Every variant x run, each with its resolved config (validated)."""
        from deepqsq.config import dump_yaml, load_config

        out = []
        for v in self.variants:
            for k in range(self.runs):
                try:
                    config = load_config(self.base, self.config_overrides(v, k))
                except ConfigError as exc:
                    raise ConfigError(f"{self.path}: variant {v.name!r}: {exc}") from None
                out.append(Task(v.name, v.slug, k, dump_yaml(config, comments=False)))
        return out


def _strings(value: Any, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ConfigError(f"{where} must be a list of KEY=VALUE strings")
    return tuple(value)


RESERVED = ("runs", "plots")


def _no_runs_or_seed(text: str, where: str) -> None:
    key = text.partition("=")[0].strip()
    if key in ("train.runs", "train.seed"):
        raise ConfigError(f"{where}: {key} is set by the comparison (use runs: and seed: of the spec)")


def _unknown(keys, allowed, where: str) -> None:
    import difflib

    for key in keys:
        if key not in allowed:
            near = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {near[0]}?)" if near else f" (known: {', '.join(allowed)})"
            raise ConfigError(f"{where}: unknown key {key!r}{hint}")


def load_spec(path: str | Path, runs: int | None = None, overrides: tuple[str, ...] = ()) -> CompareSpec:
    """Read and validate a spec; ``runs`` overrides its run count, ``overrides`` are
    ``--set`` overrides for every variant (applied last).

    Raises:
        ConfigError: On any problem, naming the key or the variant.

    """
    from deepqsq.config.loader import read_yaml

    p = Path(path)
    data = read_yaml(p)
    _unknown(data, SPEC_KEYS, str(p))
    for key in ("base", "runs", "variants"):
        if key not in data:
            raise ConfigError(f"{p}: missing key {key!r}")
    base = data["base"]
    if base is not None and not isinstance(base, str):
        raise ConfigError(f"{p}: base must be a config path (relative to the spec) or null")
    base_path = None if base is None else (p.parent / base)
    if base_path is not None and not base_path.is_file():
        raise ConfigError(f"{p}: base {base!r}: no such file ({base_path})")
    n = data["runs"] if runs is None else runs
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"{p}: runs must be a positive integer, got {n!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{p}: seed must be a non-negative integer, got {seed!r}")
    raw = data["variants"]
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{p}: variants must be a non-empty list of {{name, set}} mappings")
    variants = []
    for i, item in enumerate(raw):
        where = f"{p}: variants[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{where} must be a mapping with name and set")
        _unknown(item, VARIANT_KEYS, where)
        name = item.get("name")
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f"{where}: name must be a non-empty string")
        variants.append(Variant(name.strip(), _strings(item.get("set"), f"{where}.set")))
    for v in variants:
        for text in (*v.overrides,):
            _no_runs_or_seed(text, f"{p}: variant {v.name!r}")
        if v.slug.startswith(".") or v.slug in RESERVED:
            raise ConfigError(f"{p}: variant name {v.name!r} is reserved; choose another")
    common = _strings(data.get("set"), f"{p}: set")
    for text in (*common, *overrides):
        _no_runs_or_seed(text, str(p))
    names = [v.name for v in variants]
    slugs = [v.slug for v in variants]
    for i, s in enumerate(slugs):
        if slugs.index(s) != i:
            raise ConfigError(
                f"{p}: variants {names[slugs.index(s)]!r} and {names[i]!r} have the same directory name {s!r}"
            )
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{p}: description must be text")
    return CompareSpec(
        p,
        base_path,
        n,
        seed,
        common,
        tuple(variants),
        description.strip(),
        tuple(overrides),
    )
