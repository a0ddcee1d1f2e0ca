"""Execute one comparison run: train a resolved config into a fresh directory.

``python -m deepqsq.compare.worker CONFIG.yaml OUT_DIR`` is what the local backend
starts per run (a separate process, so a crash or a kill loses only that run); the
Ray backend calls :func:`execute_to_files` inside a Ray task and ships the files back.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path


def execute(config_yaml: str, out_dir: str | Path) -> dict:
    """Train the config (YAML text) into ``out_dir``; returns the summary."""
    import yaml

    from deepqsq.config.loader import from_dict
    from deepqsq.training.run import prepare, train

    config = from_dict(yaml.safe_load(config_yaml))
    return train(prepare(config), Path(out_dir), progress=False)


def execute_to_files(config_yaml: str) -> dict[str, bytes]:
    """Train in a temporary directory; returns ``{relative path: content}`` of every file
    but the checkpoint (a finished run is not resumed).
    """
    with tempfile.TemporaryDirectory(prefix="deepqsq-run-") as tmp:
        execute(config_yaml, tmp)
        root = Path(tmp)
        files = sorted(f for f in root.rglob("*") if f.is_file() and f.name != "checkpoint.pkl")
        return {str(f.relative_to(root)): f.read_bytes() for f in files}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the worker process; errors end with one line on stderr, status 1."""
    import warnings

    from deepqsq.errors import one_line

    argv = sys.argv[1:] if argv is None else argv
    config_path, out_dir = argv
    warnings.simplefilter("ignore")
    try:
        execute(Path(config_path).read_text(), out_dir)
    except Exception as exc:  # reported by the driver, which records the run as failed
        print(f"{type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
