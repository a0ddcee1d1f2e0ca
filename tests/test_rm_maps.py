"""The published Water and Craft maps, read from package data, are the maps the code held.

The digests were computed from ``envs/rm/water_maps.py`` and ``envs/rm/craft_maps.py``
when the maps were Python literals, before they moved to ``envs/rm/maps/*.json``:
``sha256(repr(MAPS))``, so a changed number, a float turned int, a list turned tuple, a
reordered key or a lost newline all change it.
"""

from __future__ import annotations

import ast
import hashlib
import re
from fnmatch import fnmatch
from pathlib import Path

from envs.rm.craft_maps import MAPS as CRAFT
from envs.rm.water_maps import MAPS as WATER

ROOT = Path(__file__).resolve().parents[1]
WATER_SHA256 = "51be0719d745b187ba3d8c420da485318a1d111552fe8d4569ef0d91d3b2c2ce"
CRAFT_SHA256 = "70e51944df92c482a8ca8d0ef5118fa3a7360d9453d4d8ab8089412b78755e38"


def digest(maps) -> str:
    return hashlib.sha256(repr(maps).encode()).hexdigest()


def test_the_loaded_maps_equal_the_maps_the_code_held():
    assert isinstance(WATER, tuple) and isinstance(CRAFT, tuple) and len(WATER) == len(CRAFT) == 11
    assert digest(WATER) == WATER_SHA256
    assert digest(CRAFT) == CRAFT_SHA256
    # a few values read off the old literals, as a second check of the digest's input
    assert WATER[0]["agent"] == {
        "pos": [342.4360850642678, 310.4431290879119],
        "vel": [0.0, 0.0],
        "radius": 15,
        "vel_delta": 30.0,
        "vel_max": 90.0,
    }
    assert WATER[10]["balls"][-1]["pos"] == [87.87499980334036, 112.99061841383535]
    assert CRAFT[0].startswith("X" * 41 + "\nX" + " " * 39 + "X\n") and CRAFT[0].endswith("X" * 41 + "\n")
    assert {len(m) for m in CRAFT} == {41 * 42}


def test_the_map_files_are_package_data():
    """A non-editable install ships the JSON files: pyproject's package-data covers each."""
    text = (ROOT / "pyproject.toml").read_text()  # tomllib is Python 3.11+; the line is plain
    section = text.split("[tool.setuptools.package-data]", 1)[1].split("\n[", 1)[0]
    patterns = ast.literal_eval(re.search(r'^"envs\.rm" = (\[.*\])$', section, re.M).group(1))
    files = sorted(p.relative_to(ROOT / "envs" / "rm").as_posix() for p in (ROOT / "envs" / "rm" / "maps").iterdir())
    assert files == ["maps/craft.json", "maps/water.json"]
    assert all(any(fnmatch(f, pattern) for pattern in patterns) for f in files)
