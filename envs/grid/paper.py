"""The paper's two grids (docs/paper.md, environments).

* ``deepqsq/SafeAbsorbingGrid-v0``: Example 1, Fig. 6, the "safe absorbing states"
  grid; ``stochastic=True`` gives the intended move with probability 0.8 and each
  perpendicular one with 0.1. Episodes start in a random non-obstacle cell that is not
  unsafe (``c``). Task: ``PHI1``.
* ``deepqsq/SlipperyGrid-v0``: Example 2, Fig. 12, a 10 x 10 grid where with
  probability 0.15 the move is replaced by a uniformly random one; start ``S`` at
  (0, 9). Task: ``PHI2`` (Eq. 32 read as docs/paper.md R5 resolves it).
"""

from __future__ import annotations

from typing import Any

from deepqsq.errors import EnvError
from envs.grid.env import GridWorldEnv, GridWorldVectorEnv

SAFE_ABSORBING_LAYOUT = """\
.   .   c   .
.   .   a   b*
#   .   c   .
b*  .   a*  .
.   c   .   c
"""

PHI1 = "(FG a | FG b) & G !c"
"""Eq. 31: eventually always a or eventually always b, never c."""


def _slippery_layout() -> str:
    rows = []
    for r in range(10):
        tokens = []
        for c in range(10):
            if (r, c) == (0, 9):
                tokens.append("S")
            elif r in (2, 3) and c in (6, 7):
                tokens.append("unsafe")
            elif (r, c) == (5, 4):
                tokens.append("goal1")
            elif r in (8, 9) and c in (0, 1):
                tokens.append("goal2")
            else:
                tokens.append(".")
        rows.append(" ".join(tokens))
    return "\n".join(rows) + "\n"


SLIPPERY_LAYOUT = _slippery_layout()

PHI2 = "GF(goal1 & F goal2) & G !unsafe"
"""Eq. 32 as intended: visit goal1 then goal2 infinitely often, never unsafe."""


def _safe_absorbing_kwargs(stochastic: bool, kwargs: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(stochastic, bool):
        raise EnvError(f"stochastic must be true or false, got {stochastic!r}")
    out = dict(layout=SAFE_ABSORBING_LAYOUT, start_exclude=("c",), default_formula=PHI1)
    out.update(dynamics="sideways", p=0.8) if stochastic else out.update(dynamics="deterministic")
    out.update(kwargs)
    return out


def _slippery_kwargs(p: float, kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(layout=SLIPPERY_LAYOUT, dynamics="uniform", p=p, default_formula=PHI2)
    out.update(kwargs)
    return out


def safe_absorbing_grid(stochastic: bool = False, **kwargs: Any) -> GridWorldEnv:
    """Example 1's grid (single run); extra keyword arguments go to GridWorldEnv."""
    return GridWorldEnv(**_safe_absorbing_kwargs(stochastic, kwargs))


def safe_absorbing_grid_vector(stochastic: bool = False, **kwargs: Any) -> GridWorldVectorEnv:
    """Example 1's grid, native vector version."""
    return GridWorldVectorEnv(**_safe_absorbing_kwargs(stochastic, kwargs))


def slippery_grid(p: float = 0.15, **kwargs: Any) -> GridWorldEnv:
    """Example 2's grid (single run)."""
    return GridWorldEnv(**_slippery_kwargs(p, kwargs))


def slippery_grid_vector(p: float = 0.15, **kwargs: Any) -> GridWorldVectorEnv:
    """Example 2's grid, native vector version."""
    return GridWorldVectorEnv(**_slippery_kwargs(p, kwargs))
