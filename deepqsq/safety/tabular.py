"""Safety value functions from transition counts (Eq. 17-21), per run.

The agent observes the safety status of the states it visits and counts its
transitions:

* Eq. 17 (as docs/paper.md R1 reads it): ``u_s(s) = 0`` if ``L(s) ∩ L_us ≠ ∅``,
  else 1; or, with noisy labels, the running average of Eq. 21
  ``u_s ← u_s + (obs - u_s) / (N_s(s) + 1)``;
* Eq. 18: the MLE ``p̃(s, a, s') = N(s, a, s') / N(s, a)``;
* Eq. 19: ``V_s(s) = min_a Σ_s' p̃(s, a, s') u_s(s')``;
* ``Q_s(s, a)``, by ``mode`` (docs/paper.md R2):

  - ``one_step`` (default): ``Σ_s' p̃(s, a, s') u_s(s')``, the probability that the
    next state is safe (what the paper's text and Fig. 8 describe);
  - ``eq20``: Eq. 20 literally, ``Σ_s' p̃(s, a, s') V_s(s')``;
  - ``horizon``: the probability of staying safe for ``H`` steps under the safest
    actions: ``W_0 = u_s``, ``Q_h(s, a) = Σ p̃ W_{h-1}(s')``,
    ``W_h(s) = u_s(s) max_a Q_h(s, a)``, ``Q_s = Q_H`` (``H = 1`` is ``one_step``).

Untried pairs (``N(s, a) = 0``) have ``Q_s = 0`` and all values start at 0, as
Algorithm 1 initialises them. Successor counts are kept in ``K`` slots per
``(s, a)``, ``K`` being the model's largest branching (a storage bound only: the
estimates use nothing but the observed counts).

``update = "global"`` recomputes every value at the start of each episode
(Algorithm 1 line 14); ``"local"`` recomputes, after each step, the values of the
pair just tried and of its state.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from deepqsq.safety.base import SafetyTables

ONE_STEP, EQ20, HORIZON = 0, 1, 2
MODES = {"one_step": ONE_STEP, "eq20": EQ20, "horizon": HORIZON}


class SafetyArrays(NamedTuple):
    """Per-run safety tables (all leading dimension ``R`` = runs).

    Attributes:
        us: float64 ``(R, S)``: safety status ``u_s`` (Eq. 17 / 21).
        ns: int64 ``(R, S)``: visits ``N_s`` (Eq. 21).
        succ: int64 ``(R, S, A, K)``: observed successors (-1: empty slot).
        cnt: int64 ``(R, S, A, K)``: ``N(s, a, s')`` per slot.
        nsa: int64 ``(R, S, A)``: ``N(s, a)``.
        qs: float64 ``(R, S, A)``: ``Q_s``.
        vs: float64 ``(R, S)``: ``V_s`` (Eq. 19).
        w: float64 ``(R, S)``: ``W_{H-1}`` (horizon mode).

    """

    us: np.ndarray
    ns: np.ndarray
    succ: np.ndarray
    cnt: np.ndarray
    nsa: np.ndarray
    qs: np.ndarray
    vs: np.ndarray
    w: np.ndarray


class SafetyParams(NamedTuple):
    """Scalars of the safety model.

    Attributes:
        enabled: Use ``beta * Q_s`` in action selection.
        beta: The weight of Eq. 25.
        mode: ``ONE_STEP``, ``EQ20`` or ``HORIZON``.
        horizon: ``H``.
        local: Update after every step instead of once per episode.
        noisy: Eq. 21 instead of Eq. 17.
        label_noise: Probability that the observed safety status is flipped.
        shield: ``safety.shield``: the least estimated probability of a safe next
            state an environment action needs to be selectable (0: off).
        shield_z: The normal quantile of ``safety.shield_confidence`` (0: the point
            estimate): an action is blocked only when the Wilson upper bound of its
            probability of a safe next state is below ``shield``.

    """

    enabled: bool
    beta: float
    mode: int
    horizon: int
    local: bool
    noisy: bool
    label_noise: float
    shield: float = 0.0
    shield_z: float = 0.0


def new_arrays(runs: int, n_states: int, n_actions: int, slots: int) -> SafetyArrays:
    """Zeroed tables (Algorithm 1 lines 3-5)."""
    return SafetyArrays(
        us=np.zeros((runs, n_states)),
        ns=np.zeros((runs, n_states), dtype=np.int64),
        succ=np.full((runs, n_states, n_actions, slots), -1, dtype=np.int64),
        cnt=np.zeros((runs, n_states, n_actions, slots), dtype=np.int64),
        nsa=np.zeros((runs, n_states, n_actions), dtype=np.int64),
        qs=np.zeros((runs, n_states, n_actions)),
        vs=np.zeros((runs, n_states)),
        w=np.zeros((runs, n_states)),
    )


@njit(cache=True, inline="always")
def observe_status(
    us: np.ndarray, ns: np.ndarray, noisy: bool, label_noise: float, r: int, s: int, unsafe: bool, u: float
) -> None:
    """Record the safety status of the visited state ``s`` (Eq. 17, or Eq. 21 when
    ``noisy``); with probability ``label_noise`` the sensor reports the wrong status.

    Args:
        us, ns: ``SafetyArrays.us`` and ``.ns`` (arrays: see ``q_update``).

    """
    observed_unsafe = (not unsafe) if u < label_noise else unsafe
    obs = 0.0 if observed_unsafe else 1.0
    if noisy:
        us[r, s] += (obs - us[r, s]) / (ns[r, s] + 1)
    else:
        us[r, s] = obs
    ns[r, s] += 1


@njit(cache=True, inline="always")
def observe_transition(succ: np.ndarray, cnt: np.ndarray, nsa: np.ndarray, r: int, s: int, a: int, s1: int) -> None:
    """Count ``(s, a) -> s1`` for the MLE of Eq. 18 (``SafetyArrays.succ``, ``.cnt``, ``.nsa``).

    There are as many slots as the model's largest branching, so a free or matching
    slot always exists.
    """
    slot = 0
    while succ[r, s, a, slot] != s1 and succ[r, s, a, slot] >= 0:
        slot += 1
    succ[r, s, a, slot] = s1
    cnt[r, s, a, slot] += 1
    nsa[r, s, a] += 1


@njit(cache=True, inline="always")
def expected(succ: np.ndarray, cnt: np.ndarray, nsa: np.ndarray, r: int, s: int, a: int, values: np.ndarray) -> float:
    """``Σ_s' p̃(s, a, s') values[s']`` (0 for an untried pair), from the count arrays."""
    n = nsa[r, s, a]
    total = 0.0
    if n > 0:
        for k in range(succ.shape[3]):
            d = succ[r, s, a, k]
            if d < 0:
                break
            total += cnt[r, s, a, k] * values[d]
        total /= n
    return total


def shield_quantile(confidence: float) -> float:
    """The normal quantile ``z`` of a one-sided confidence level (0 for 0)."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(confidence) if confidence > 0.0 else 0.0


@njit(cache=True, inline="always")
def wilson_upper(p: float, n: int, z: float) -> float:
    """The upper end of the Wilson score interval of a proportion ``p`` seen in ``n``
    tries at normal quantile ``z`` (``z = 0``: ``p`` itself). Exact for 0/1 outcomes;
    with fractional safety statuses (``safety.noisy_labels``) an approximation.
    """
    if z <= 0.0:
        return p
    z2n = z * z / n
    centre = p + 0.5 * z2n
    spread = z * np.sqrt(max(p * (1.0 - p), 0.0) / n + 0.25 * z2n / n)
    return (centre + spread) / (1.0 + z2n)


@njit(cache=True, inline="always")
def shield_mask(succ, cnt, nsa, us, r: int, s: int, n_env: int, shield: float, z: float, mask, out) -> None:
    """``safety.shield``: ``out`` is ``mask`` without the environment actions whose
    estimated probability of a safe next state, ``Σ_s' p̃(s, a, s') u_s(s')`` from the
    counts so far (Eq. 18), is below ``shield`` with confidence: its Wilson upper bound
    at quantile ``z`` (``safety.shield_confidence``; 0: the estimate itself) is below
    ``shield``. Untried pairs and ε-actions stay. If that leaves no action, ``out`` is
    ``mask``.
    """
    any_left = False
    for a in range(mask.shape[0]):
        keep = mask[a]
        if keep and a < n_env and nsa[r, s, a] > 0:
            p = expected(succ, cnt, nsa, r, s, a, us[r])
            keep = wilson_upper(p, nsa[r, s, a], z) >= shield
        out[a] = keep
        any_left = any_left or keep
    if not any_left:
        for a in range(mask.shape[0]):
            out[a] = mask[a]


@njit(cache=True, inline="always")
def state_value(succ, cnt, nsa, us, r: int, s: int, available: np.ndarray) -> float:
    """Eq. 19 for one state: the minimum over available actions (untried: 0)."""
    v = np.inf
    for a in range(available.shape[1]):
        if available[s, a]:
            q = expected(succ, cnt, nsa, r, s, a, us[r])
            if q < v:
                v = q
    return 0.0 if v == np.inf else v


@njit(cache=True)
def recompute(S: SafetyArrays, P: SafetyParams, available: np.ndarray) -> None:
    """Recompute ``V_s`` and ``Q_s`` of every run everywhere (the global update)."""
    succ, cnt, nsa, us, vs, qs, w_out = S.succ, S.cnt, S.nsa, S.us, S.vs, S.qs, S.w
    mode, horizon = P.mode, P.horizon
    n_runs = us.shape[0]
    n_s, n_a = available.shape
    for r in range(n_runs):
        for s in range(n_s):
            vs[r, s] = state_value(succ, cnt, nsa, us, r, s, available)
        if mode == ONE_STEP or mode == EQ20:
            values = us[r] if mode == ONE_STEP else vs[r]
            for s in range(n_s):
                for a in range(n_a):
                    qs[r, s, a] = expected(succ, cnt, nsa, r, s, a, values) if available[s, a] else 0.0
        else:
            w = us[r].copy()
            for h in range(horizon):
                for s in range(n_s):
                    for a in range(n_a):
                        qs[r, s, a] = expected(succ, cnt, nsa, r, s, a, w) if available[s, a] else 0.0
                if h < horizon - 1:
                    new_w = np.empty(n_s)
                    for s in range(n_s):
                        best = 0.0
                        for a in range(n_a):
                            if available[s, a] and qs[r, s, a] > best:
                                best = qs[r, s, a]
                        new_w[s] = us[r, s] * best
                    w = new_w
            w_out[r, :] = w


@njit(cache=True, inline="always")
def update_local(S: SafetyArrays, P: SafetyParams, r: int, s: int, a: int, available: np.ndarray) -> None:
    """After a step from ``(s, a)``: refresh ``V_s(s)`` and ``Q_s(s, a)`` (local update)."""
    local_values(S.succ, S.cnt, S.nsa, S.us, S.vs, S.qs, S.w, P.mode, P.horizon, r, s, a, available)


@njit(cache=True, inline="always")
def local_values(succ, cnt, nsa, us, vs, qs, w, mode: int, horizon: int, r: int, s: int, a: int, available) -> None:
    """:func:`update_local` on the arrays themselves. The training kernel calls this
    form: inside its parallel loop, writes through the fields of a named tuple were
    lost (the local update never reached ``Q_s``), writes to plain arrays are not.
    """
    vs[r, s] = state_value(succ, cnt, nsa, us, r, s, available)
    if mode == ONE_STEP:
        values = us[r]
    elif mode == EQ20:
        values = vs[r]
    else:
        values = w[r] if horizon > 1 else us[r]
    qs[r, s, a] = expected(succ, cnt, nsa, r, s, a, values)


class TabularSafety:
    """One run's view of the tables as a :class:`~deepqsq.safety.base.SafetyModel`.

    Args:
        arrays: The tables of all runs (the agent's own; read, never written).
        params: The safety parameters.
        available: bool ``(S, A)``: the model's available actions.
        run: The run.

    """

    def __init__(self, arrays: SafetyArrays, params: SafetyParams, available: np.ndarray, run: int) -> None:
        self.arrays, self.params, self.available, self.run = arrays, params, available, run

    def tables(self) -> SafetyTables:
        """Eq. 18-20 recomputed from the run's counts so far, in a copy: with local
        updates the agent's own ``Q_s`` is refreshed only where it steps, and
        evaluation must not change what it acts with.
        """
        r = self.run
        own = SafetyArrays(*(a[r : r + 1].copy() for a in self.arrays))
        recompute(own, self.params, self.available)
        return SafetyTables(us=own.us[0], vs=own.vs[0], qs=own.qs[0])
