"""Headless matplotlib for the figure modules (:mod:`deepqsq.training.plots`,
:mod:`deepqsq.compare.plots`, :mod:`deepqsq.quantum.plots`): a foundation module, so that
drawing a figure does not make one package import another's plots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (matplotlib is imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: Path) -> None:
    """Write ``fig`` to ``path`` as a PNG (110 dpi, tight bounding box) atomically, then close it."""
    import io

    from deepqsq.io import write_bytes_atomic

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    write_bytes_atomic(path, buf.getvalue())
    pyplot().close(fig)
