"""Atomic file output: a reader never sees a half-written result."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def read_text(path: str | os.PathLike, error: type[Exception]) -> str:
    """A file's text, or ``error("PATH: cannot read (reason)")``."""
    p = Path(path)
    try:
        return p.read_text()
    except OSError as exc:
        raise error(f"{p}: cannot read ({exc.strerror or exc})") from None


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path`` and rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Atomic text write (UTF-8)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Atomic JSON write, pretty-printed."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """CSV text: a header, then one line per row; booleans as 0/1, floats in their
    shortest round-trip form, NaN and infinities as empty cells.
    """

    def cell(x: Any) -> str:
        if isinstance(x, bool | np.bool_):
            return str(int(x))
        if isinstance(x, float | np.floating):
            return repr(float(x)) if math.isfinite(x) else ""
        if isinstance(x, np.integer):
            return str(int(x))
        text = str(x)
        return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text

    return ",".join(columns) + "\n" + "".join(",".join(cell(v) for v in row) + "\n" for row in rows)
