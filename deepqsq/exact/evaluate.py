"""Exact evaluation of tasks and policies on environments with an exact model.

* :func:`pmax`: the maximal probability of satisfying the task from the initial
  distribution and from every state (product with the E-LDGBA, accepting maximal end
  components, maximal reachability), with an optimal memoryless product policy.
* :func:`policy_satisfaction`: the exact satisfaction probability of a given
  product policy, deterministic or stochastic (its Markov chain's accepting bottom
  SCCs and their absorption probabilities).
* :func:`horizon_metrics`: horizon-bounded exact metrics of a policy for tasks
  where Pmax is 0 (docs/paper.md R10): the probability of no violation within
  ``H`` steps, the expected number of completed rounds within ``H`` steps, and the
  probability of completing one round before any violation.

Policies are given per product state of an :class:`ExactProduct`: an int array of
product actions (``(n,)``), or a float array of action probabilities
(``(n, A + n_eps)``); collapsed sink states are ignored.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from deepqsq.exact.dd import EPS
from deepqsq.exact.product import ExactProduct, build_product
from deepqsq.exact.solve import (
    DEFAULT_PRECISION,
    MAX_SECONDS,
    Bounds,
    accepting_bsccs,
    chain_entries,
    chain_matrix,
    chain_reach,
    csr_entries,
    end_components,
    max_reach,
    mec_policy,
    spread,
)
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.product.task import Task


def per_start(p: ExactProduct, values: np.ndarray) -> tuple[np.ndarray, float]:
    """Values of the start pairs per environment state (NaN where the product was not
    built from that state) and their average under the initial distribution (divided
    by its sum, as rows are: :func:`_average`).
    """
    reached = p.start >= 0
    per_state = np.where(reached, values[np.maximum(p.start, 0)], np.nan)
    return per_state, _average(p.model.initial[reached], per_state[reached])[0]


def _average(weights: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """``(q, error)``: ``q`` the float64 nearest ``sum w v / sum w`` and a bound on
    ``|sum w v / sum w - q|``, the exact sums taken over the float64 inputs.

    The products are split exactly into two float64 each (Dekker) and summed with
    ``math.fsum`` (correctly rounded); the residual ``sum w v - q sum w`` is summed the
    same way, so the error is exact up to a few ulps of itself (0 where ``q`` is exact).
    """
    import math

    from deepqsq.exact.dd import two_products

    w = np.asarray(weights, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if not len(w):
        return 0.0, 0.0
    hi, lo = two_products(w, v)
    terms = np.concatenate([hi, lo]).tolist()
    mass = math.fsum(w.tolist())
    q = math.fsum(terms) / mass
    qh, ql = two_products(w, np.full_like(w, q))
    residual = abs(math.fsum(terms + (-qh).tolist() + (-ql).tolist()))
    error = residual * (1 + 4 * EPS) / mass
    return q, float(np.nextafter(error, np.inf)) if error > 0 else 0.0


def _with_initial(p: ExactProduct, precision: float, values: np.ndarray) -> float:
    """A precision that also covers the average under the initial distribution: the
    per-state error (an average moves by at most that) plus the average's rounding.
    """
    reached = p.start >= 0
    _, rounding = _average(p.model.initial[reached], values[p.start[reached]])
    if rounding == 0.0:
        return precision
    return float(np.nextafter(precision + rounding, np.inf))


class PmaxZeroWarning(UserWarning):
    """Pmax is 0 from the start: satisfaction probability cannot rank policies."""


PMAX_ZERO_MESSAGE = (
    "Pmax = 0 from the initial state: no policy satisfies the task with positive probability, "
    "so satisfaction cannot rank policies; use the horizon-bounded metrics"
)


@dataclass(frozen=True, eq=False)
class PmaxResult:
    """Result of :func:`pmax`.

    Attributes:
        pmax: Pmax from the model's initial distribution.
        per_state: float64 ``(n_env_states,)``: Pmax when starting in each state (NaN
            for states the product was not built from).
        values: float64 ``(n_product_states,)``: Pmax from each product state.
        policy: int64 ``(n_product_states,)``: an optimal product action per state
            (-1 for collapsed sinks): it stays in an accepting end component once
            there and visits its accepting transitions infinitely often.
            Its exact satisfaction probability lies within ``precision`` of
            ``values`` too (its own value is bounded soundly, see
            docs/evaluation.md).
        product: The product MDP.
        n_mecs: Number of maximal end components.
        n_accepting_mecs: How many of them are accepting.
        precision: Guaranteed absolute error: in every product state, both Pmax and
            the satisfaction probability of ``policy`` lie within ``precision`` of
            ``values`` (so ``pmax`` and ``per_state`` are within it too).
        lower, upper: float64 ``(n_product_states,)``: the sound interval around
            ``values`` that holds both.
        method: How the quantitative part was solved (``graph``: every value is 0
            or 1 by exact graph analysis; ``interval iteration``).

    """

    pmax: float
    per_state: np.ndarray
    values: np.ndarray
    policy: np.ndarray
    product: ExactProduct
    n_mecs: int
    n_accepting_mecs: int
    precision: float = 0.0
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    method: str = "graph"

    def as_dict(self, per_state: bool = False) -> dict:
        """Plain values for JSON output."""
        out = {
            "pmax": float(self.pmax),
            "states": int(self.product.model.n_states),
            "product_states": int(self.product.n_states),
            "product_choices": int(self.product.n_choices),
            "automaton_states": int(self.product.task.ldgba.n_states),
            "eldgba_states": int(self.product.task.automaton.n_states),
            "accepting_sets": int(self.product.task.ldgba.n_sets),
            "mecs": self.n_mecs,
            "accepting_mecs": self.n_accepting_mecs,
            "precision": self.precision,
            "method": self.method,
        }
        if per_state:
            model = self.product.model
            out["per_state"] = {model.name(s): float(v) for s, v in enumerate(self.per_state)}
        return out


def pmax(
    model: ExplicitMDP,
    task: Task | str,
    product: ExactProduct | None = None,
    warn: bool = True,
    precision: float = DEFAULT_PRECISION,
    max_seconds: float = MAX_SECONDS,
) -> PmaxResult:
    """Maximal satisfaction probability of ``task`` on ``model``, with a guarantee.

    Args:
        model: The exact model.
        task: A :class:`Task` or an LTL formula.
        product: A product already built for ``model`` and ``task`` (reused).
        warn: Emit :class:`PmaxZeroWarning` when Pmax from the start is 0, and
            :class:`PrecisionWarning` when ``precision`` was not reached.
        precision: The absolute error bound to reach (``PmaxResult.precision``
            reports the one reached).
        max_seconds: Time allowed for interval iteration before it reports the
            precision it has.

    """
    if not precision > 0:
        raise ValueError(f"precision must be positive, got {precision}")
    task = Task.make(task)
    p = product if product is not None else build_product(model, task)
    mecs = end_components(p)
    target = mecs.target
    reach = max_reach(p, target, precision, max_seconds)
    inside = mec_policy(p, mecs)
    choice = np.where(target, inside, reach.policy)
    # Pmax and the policy's own value both lie in [policy's lower bound, Pmax's upper bound].
    # Both bounds are proofs, so the policy's lower bound never exceeds Pmax's upper
    # bound; should rounding ever make it, the interval holds both.
    lower = reach.policy_bounds.lower
    if np.any(lower > reach.bounds.upper):
        warnings.warn(
            "internal inconsistency: a policy's certified lower bound exceeds Pmax's upper bound; "
            "the reported interval holds both (please report this model)",
            RuntimeWarning,
            stacklevel=2,
        )
    upper = np.maximum(reach.bounds.upper, lower)
    values = np.clip((lower + upper) / 2, 0.0, 1.0)
    reached = spread(lower, upper, values)
    policy = np.where(choice >= 0, p.choice_action[np.maximum(choice, 0)], -1)
    policy = np.where(p.collapsed, -1, policy)
    per_state, result = per_start(p, values)
    reached = _with_initial(p, reached, values)
    if warn and result <= 0.0:
        warnings.warn(PMAX_ZERO_MESSAGE, PmaxZeroWarning, stacklevel=2)
    if warn and reached > precision:
        warnings.warn(_precision_message("Pmax", reached, precision), PrecisionWarning, stacklevel=2)
    return PmaxResult(
        pmax=result,
        per_state=per_state,
        values=values,
        policy=policy,
        product=p,
        n_mecs=int(len(mecs.accepting)),
        n_accepting_mecs=int(mecs.accepting.sum()),
        precision=reached,
        lower=lower,
        upper=upper,
        method=reach.bounds.method,
    )


class PrecisionWarning(UserWarning):
    """A value could not be bounded to the requested precision in the time allowed."""


def _precision_message(what: str, reached: float, asked: float) -> str:
    return (
        f"{what}: precision {reached:.3g} reached, {asked:.3g} asked (the chain's absorption times are too "
        "long for the time allowed); the reported value is within the reached precision"
    )


def choice_weights(p: ExactProduct, policy: np.ndarray) -> np.ndarray:
    """float64 ``(n_choices,)``: probability of each choice under ``policy``.

    Raises:
        ValueError: If the policy uses unavailable actions, has the wrong shape, or
            its probabilities do not sum to 1 over available actions.

    """
    policy = np.asarray(policy)
    if policy.dtype.kind in "iu":
        weights = np.zeros(p.n_choices)
        weights[p.choices_of(policy)] = 1.0
        return weights
    if policy.shape != (p.n_states, p.n_actions):
        raise ValueError(f"stochastic policy has shape {policy.shape}, expected ({p.n_states}, {p.n_actions})")
    if (policy < 0).any():
        raise ValueError("stochastic policy has negative probabilities")
    mask = p.action_mask()
    live = ~p.collapsed
    off = (policy * ~mask)[live].sum(axis=1)
    if (off > 1e-9).any():
        x = int(np.flatnonzero(live)[np.argmax(off > 1e-9)])
        raise ValueError(f"stochastic policy puts mass on unavailable actions in product state {x}")
    totals = policy[live].sum(axis=1)
    if (np.abs(totals - 1.0) > 1e-9).any():
        x = int(np.flatnonzero(live)[np.argmax(np.abs(totals - 1.0) > 1e-9)])
        raise ValueError(
            f"stochastic policy probabilities sum to {totals[np.flatnonzero(live) == x][0]:.6g} in product state {x}"
        )
    cs, ca = p.choice_state, p.choice_action
    return np.where(ca >= 0, policy[cs, np.maximum(ca, 0)], 1.0)


@dataclass(frozen=True, eq=False)
class Satisfaction:
    """Result of :func:`policy_satisfaction`.

    Attributes:
        probability: From the model's initial distribution.
        per_state: float64 ``(n_env_states,)``: from each environment start state.
        values: float64 ``(n_product_states,)``: from each product state.
        precision: Guaranteed absolute error of every value above.
        method: ``graph`` (every value 0 or 1 by graph analysis), ``certified LU``
            or ``interval iteration`` (docs/evaluation.md).

    """

    probability: float
    per_state: np.ndarray
    values: np.ndarray
    precision: float = 0.0
    method: str = "graph"


def policy_satisfaction(
    p: ExactProduct,
    policy: np.ndarray,
    precision: float = DEFAULT_PRECISION,
    max_seconds: float = MAX_SECONDS,
    warn: bool = True,
    max_sweeps: int | None = None,
) -> Satisfaction:
    """Probability that ``policy`` satisfies the task (Büchi acceptance of the
    product: accepting transitions infinitely often), with a guaranteed precision.

    The accepting bottom SCCs of the policy's chain are found by graph analysis;
    the probability of reaching them is bounded by :func:`~deepqsq.exact.solve.chain_reach`.

    Args:
        p: The product.
        policy: A product policy (see the module docstring).
        precision: The absolute error bound to reach.
        max_seconds: Time allowed for interval iteration, where the certified LU
            solve is not tight enough.
        warn: Emit :class:`PrecisionWarning` when ``precision`` was not reached.
        max_sweeps: Cap on interval-iteration sweeps (makes the result independent of
            the machine's speed; the training reports use it).

    """
    P, acc, _ = chain_matrix(p, choice_weights(p, policy))
    good = accepting_bsccs(P, acc)
    bounds = chain_reach(P, good, precision, max_seconds, max_sweeps)
    _check_precision("policy satisfaction", bounds, precision, warn)
    per_state, probability = per_start(p, bounds.value)
    return Satisfaction(
        probability=probability,
        per_state=per_state,
        values=bounds.value,
        precision=_with_initial(p, bounds.precision, bounds.value),
        method=bounds.method,
    )


def _check_precision(what: str, bounds: Bounds, precision: float, warn: bool) -> None:
    if not precision > 0:
        raise ValueError(f"precision must be positive, got {precision}")
    if warn and bounds.precision > precision:
        warnings.warn(_precision_message(what, bounds.precision, precision), PrecisionWarning, stacklevel=3)


@dataclass(frozen=True, eq=False)
class HorizonMetrics:
    """Result of :func:`horizon_metrics` (docs/paper.md R10).

    Each metric is given from the initial distribution and per environment start
    state (``*_per_state`` arrays).

    Attributes:
        horizon: ``H``, in product steps (ε-moves count as steps).
        p_safe: Probability of no violation within ``H`` steps.
        expected_rounds: Expected number of completed rounds within ``H`` steps.
        p_round_before_violation: Probability of completing a round before any
            violation (no horizon).
        precision: Guaranteed absolute error of ``p_round_before_violation``
            (the two finite-horizon metrics are computed by ``H`` exact
            backward steps: their only error is floating-point rounding).

    """

    horizon: int
    p_safe: float
    expected_rounds: float
    p_round_before_violation: float
    p_safe_per_state: np.ndarray
    expected_rounds_per_state: np.ndarray
    p_round_before_violation_per_state: np.ndarray
    precision: float = 0.0

    def as_dict(self) -> dict:
        """Plain values for JSON output (initial-distribution figures)."""
        return {
            "horizon": self.horizon,
            "p_no_violation": self.p_safe,
            "expected_rounds": self.expected_rounds,
            "p_round_before_violation": self.p_round_before_violation,
            "p_round_before_violation_precision": self.precision,
        }


def horizon_metrics(
    p: ExactProduct,
    policy: np.ndarray,
    horizon: int,
    precision: float = DEFAULT_PRECISION,
    max_seconds: float = MAX_SECONDS,
    warn: bool = True,
    max_sweeps: int | None = None,
) -> HorizonMetrics:
    """Horizon-bounded exact metrics of a policy.

    Args:
        p: The product.
        policy: A product policy (see the module docstring).
        horizon: ``H >= 1``.
        precision, max_seconds, warn, max_sweeps: For ``p_round_before_violation``,
            as in :func:`policy_satisfaction`.

    """
    if horizon < 1:
        raise ValueError(f"horizon must be at least 1, got {horizon}")
    weights = choice_weights(p, policy)
    # The finite-horizon metrics step with each chosen row divided by its sum.
    rows, cols, w, t = chain_entries(p, weights, normalise=True)
    n = p.n_states
    P = csr_entries(rows, cols, w, (n, n))
    viol = p.violation
    r = np.bincount(rows, weights=w * p.tr_round[t], minlength=n)
    safe = (~viol).astype(float)
    rounds = np.zeros(p.n_states)
    for _ in range(horizon):
        safe = np.where(viol, 0.0, P @ safe)
        rounds = r + P @ rounds
    # One round before violation: reachability of an extra absorbing state "round
    # done" that every round-completing transition enters instead of its target.
    # One entry per product transition, as in the chain (no float sums of entries).
    rows, cols, w, t = chain_entries(p, weights)
    cols = np.where(p.tr_round[t], n, cols)
    M = csr_entries(np.r_[rows, n], np.r_[cols, n], np.r_[w, 1.0], (n + 1, n + 1))
    done = np.zeros(n + 1, dtype=bool)
    done[n] = True
    bounds = chain_reach(M, done, precision, max_seconds, max_sweeps)
    _check_precision("P(round before violation)", bounds, precision, warn)
    first = bounds.value[:n]
    (safe_s, safe_0), (rounds_s, rounds_0), (first_s, first_0) = (per_start(p, v) for v in (safe, rounds, first))
    return HorizonMetrics(
        horizon=int(horizon),
        p_safe=safe_0,
        expected_rounds=rounds_0,
        p_round_before_violation=first_0,
        p_safe_per_state=safe_s,
        expected_rounds_per_state=rounds_s,
        p_round_before_violation_per_state=first_s,
        precision=_with_initial(p, spread(bounds.lower[:n], bounds.upper[:n], bounds.value[:n]), first),
    )


def max_expected_rounds(p: ExactProduct, horizon: int) -> tuple[float, np.ndarray]:
    """The most completed rounds any policy expects within ``horizon`` product steps.

    Finite-horizon dynamic programming over the product:
    ``V_0 = 0``, ``V_{t+1}(x) = max_c sum_x' P(x' | c) (round(c, x') + V_t(x'))``;
    the violation sink earns nothing, so risk is priced in. With ``Pmax = 1`` (any
    safe recurrent policy satisfies the task) this is the yardstick for how well a
    learned policy works the task: :func:`horizon_metrics` gives its own figure.

    Returns:
        ``(from the initial distribution, per environment start state)``.

    """
    if horizon < 1:
        raise ValueError(f"horizon must be at least 1, got {horizon}")
    import scipy.sparse as sp

    # Each choice's row divided by its sum (where it is not exactly 1).
    total = np.bincount(p.tr_choice, weights=p.tr_prob, minlength=p.n_choices)
    scale = np.where((total > 0) & (total != 1.0), 1.0 / np.where(total > 0, total, 1.0), 1.0)
    M = sp.diags(scale) @ p.matrix
    gain = scale * np.bincount(p.tr_choice, weights=p.tr_prob * p.tr_round, minlength=p.n_choices)
    starts = p.choice_ptr[:-1]
    v = np.zeros(p.n_states)
    for _ in range(horizon):
        v = np.maximum.reduceat(gain + M @ v, starts)
    per_state, value = per_start(p, v)
    return value, per_state
