"""Double-double arithmetic (compiled): values with about 32 significant digits.

A double-double number is an unevaluated sum ``hi + lo`` of two float64 with
``|lo| <= ulp(hi) / 2`` (Dekker 1971; Knuth's two-sum, Dekker's two-product). It is
what makes the certificates of :mod:`deepqsq.exact.certify` possible: a drifting
chain amplifies the rounding error of its values by its absorption time (10^6 to
10^12 moves on frozen lakes), so float64 values (1e-16) carry errors of 1e-10 to
1e-4, and no float64 candidate passes an exact fixed-point check; double-double
values (1e-32) keep them below 1e-20.

The one operation the certificates need is the *excess* of a choice ``c`` of a state
``x`` against values ``v``,

    excess(c) = sum over successors y outside x's node of P(c, y) (v(y) - v(x)),

which is ``(B_c v)(x) - v(x)`` times the probability of leaving the node (moves inside
the node, self-loops included, drop out exactly, whatever the rounding of the row's
sum). :func:`excess` returns it with a rigorous bound on its rounding error, so that a
sign test ``excess + error <= 0`` is a proof for the model whose rows are the given
float64 probabilities divided by their sums.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EPS = 2.0**-53
"""The unit roundoff of float64."""


@njit(cache=True, inline="always")
def two_sum(a: float, b: float) -> tuple[float, float]:
    """``a + b = s + e`` exactly (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@njit(cache=True, inline="always")
def two_prod(a: float, b: float) -> tuple[float, float]:
    """``a * b = p + e`` exactly (Dekker's splitting; no FMA needed)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@njit(cache=True)
def excess(
    choices: np.ndarray,
    choice_state: np.ndarray,
    node_of: np.ndarray,
    tr_ptr: np.ndarray,
    tr_dst: np.ndarray,
    tr_prob: np.ndarray,
    vh: np.ndarray,
    vl: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The excess of each listed choice against double-double values ``vh + vl``.

    A successor ``y`` is *inside* when ``node_of[y] == node_of[x] >= 0`` (the same node,
    the state itself included); only outside successors count.

    Args:
        choices: int64 ``(k,)``: the choices.
        choice_state: int64 per choice: its state ``x``.
        node_of: int64 per state: its node (-1: a settled state, a node of its own).
        tr_ptr, tr_dst, tr_prob: the model's CSR of transitions per choice.
        vh, vl: float64 per state: the values (``|v| <= 2``).

    Returns:
        ``(value, error, mass)``, float64 ``(k,)`` each: the excess rounded to float64,
        a bound on ``|true excess - value|``, and the probability of leaving the node.

    """
    k = choices.shape[0]
    value = np.zeros(k)
    error = np.zeros(k)
    mass = np.zeros(k)
    for i in range(k):
        c = choices[i]
        x = choice_state[c]
        u = node_of[x]
        hi = 0.0
        lo = 0.0
        m = 0.0
        scale = 0.0
        terms = 0
        for t in range(tr_ptr[c], tr_ptr[c + 1]):
            y = tr_dst[t]
            if u >= 0 and node_of[y] == u:
                continue
            p = tr_prob[t]
            dh, de = two_sum(vh[y], -vh[x])
            dh, de = two_sum(dh, de + (vl[y] - vl[x]))
            ph, pe = two_prod(p, dh)
            hi, e = two_sum(hi, ph)
            lo += e + (pe + p * de)
            m += p
            scale += p * (abs(vh[y]) + abs(vh[x]) + abs(dh))
            terms += 1
        s, e = two_sum(hi, lo)
        value[i] = s
        # Differences, products and the running sum of the high parts are exact
        # (two-sum, two-product); what is rounded are the low parts: each term's by
        # at most 6 EPS^2 times its scale, the running low sum by EPS times its size
        # (at most terms * EPS * scale) per addition. The final rounding to float64
        # costs |e|; underflow in the products at most a few subnormal ulps per term
        # (2^-1070 allowed).
        error[i] = abs(e) + (2.0 * terms * terms + 16.0) * EPS * EPS * scale + (terms + 1) * 2.0**-1070
        mass[i] = m
    return value, error, mass


def two_products(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a * b = p + e`` exactly, elementwise (Dekker's splitting, vectorised)."""
    p = a * b
    split = 134217729.0
    c = split * a
    ah = c - (c - a)
    al = a - ah
    c = split * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def dd_add(ah: np.ndarray, al: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(ah + al) + b`` as double-double arrays (``b`` float64)."""
    s = ah + b
    bb = s - ah
    e = (ah - (s - bb)) + (b - bb) + al
    hi = s + e
    return hi, e - (hi - s)


def dd_scaled(ah: np.ndarray, al: np.ndarray, eta: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(ah + al) + eta * t`` as double-double arrays, the product kept exact."""
    p, perr = two_products(np.full_like(t, eta), t)
    hi, lo = dd_add(ah, al, p)
    return dd_add(hi, lo, perr)


def round_up(hi: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """The least float64 at or above ``hi + lo``."""
    return np.where(lo > 0, np.nextafter(hi, np.inf), hi)


def round_down(hi: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """The greatest float64 at or below ``hi + lo``."""
    return np.where(lo < 0, np.nextafter(hi, -np.inf), hi)
