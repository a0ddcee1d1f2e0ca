"""Our Reward Machines benchmark runs against the published curves: tables, figures and
aggregate statistics (what ``scripts/rm_benchmark.py`` prints and draws).

Input: runs in memory (:class:`RunLog`: a run's map, budget, curve and episode log),
grouped by learner. This module reads no directory layout: ``scripts/rm_benchmark.py``
builds the runs from run directories trained with ``benchmark.metric: rm`` and from the
output of ``deepqsq compare`` (its ``load_runs`` and ``load_comparison``).

Per learner (:class:`LearnerResult`): the median and 25th / 75th percentile curves over
its runs (maps × seeds, as the published summaries pool them), where the median first
reaches 0.9 and 0.95, the final percentiles, and the interquartile mean of the final
values with a 95% stratified bootstrap interval (rliable; strata: maps). Performance
profiles (rliable: the fraction of runs whose final value exceeds ``τ``, with
bootstrap bands) compare learners run for run.

The Water world has no model: each curve divides by the best reward per step of an
episode, and :func:`renormalize_best` makes that the best over every run of the map
across all learners given, as the published export takes the best over its agents.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deepqsq.benchmarks.rm_metric import (
    Setting,
    first_reaching,
    iqm_interval,
    percentiles,
    read_summary,
    tail_mean,
    tick_values,
)

AGENTS = ("ql", "ql-rs", "hrm", "crm")
"""The published agents (``<suite>-<agent>.txt`` in the published folder)."""


@dataclass
class RunLog:
    """One run: its map, budget, curve and episode log."""

    directory: Path
    run: int
    map: int
    setting: Setting
    curve: list[float | None]
    lengths: list[int] = field(default_factory=list)
    """Env steps of each logged episode, in order."""
    rewards: list[float] = field(default_factory=list)
    """1 for a completed episode, else 0."""
    optimal: float = 1.0
    """The reward per step the curve was divided by (``normalized_optimal``)."""
    blocks: list[int] = field(default_factory=list)
    """The training block (``train.episodes`` index, from 1) each episode was logged in."""
    block_steps: int = 0
    """Env steps per training block (0: unknown)."""

    @property
    def final(self) -> float:
        """The last filled tick (0 when none is)."""
        return next((v for v in reversed(self.curve) if v is not None), 0.0)

    def redraw(self) -> None:
        """Recompute :attr:`curve` from the episode log, the setting and the normaliser."""
        self.curve = tick_values(self.lengths, self.rewards, self.optimal, self.setting)

    def at(self, steps: int | None) -> float:
        """The curve at the last filled tick at or before ``steps`` env steps (None: the
        final value; 0 when no tick is filled by then).
        """
        if steps is None:
            return self.final
        n = int(steps // (self.setting.total_steps / self.setting.ticks))
        return next((v for v in reversed(self.curve[:n]) if v is not None), 0.0)


def truncate(groups: dict[str, list[RunLog]], budget: int) -> None:
    """Redraw every run as if it had been trained for ``budget`` env steps (a whole
    number of its training blocks): the episodes logged in those blocks, the ticks of
    that budget, the same normaliser. A run is deterministic given its seed and the
    exploration schedule counts blocks, so this is the log a run with that budget
    makes (for Water, call :func:`renormalize_best` after it: the best episode is then
    the best within the budget).

    Raises:
        ValueError: A run with a smaller budget, a budget that is not a whole number of
            blocks, or a run without an episode log.

    """
    for runs in groups.values():
        for r in runs:
            if budget > r.setting.total_steps:
                raise ValueError(f"{r.directory}: trained for {r.setting.total_steps:,} env steps, not {budget:,}")
            if not r.lengths or not r.block_steps:
                raise ValueError(f"{r.directory}: no episode log (episodes.csv) to cut at {budget:,} env steps")
            if budget % r.block_steps:
                raise ValueError(
                    f"{r.directory}: {budget:,} env steps is not a whole number of {r.block_steps:,}-step blocks"
                )
            keep = sum(1 for b in r.blocks if b * r.block_steps <= budget)
            r.lengths, r.rewards, r.blocks = r.lengths[:keep], r.rewards[:keep], r.blocks[:keep]
            r.setting = Setting(r.setting.window, budget, r.setting.ticks)
            r.redraw()


def retick(groups: dict[str, list[RunLog]], tick_steps: int) -> None:
    """Redraw every run at ticks of ``tick_steps`` env steps over its budget, the same
    window and normaliser (for Water, call :func:`renormalize_best` after it).

    The export samples a budget at a fixed number of ticks (200 for Water), so a run
    with a smaller budget than the published 2,000,000 is sampled more finely than the
    published curves: a 480,000-step run every 2,400 steps against their 10,000. Where
    "the median first reaches 0.95" is compared, a finer grid has more chances to catch
    a short spike; ``retick(groups, 10_000)`` reads our runs on the published grid.

    Raises:
        ValueError: A tick that is not positive, a budget that is not a whole number of
            ticks, or a run without an episode log.

    """
    if tick_steps <= 0:
        raise ValueError(f"ticks of {tick_steps:,} env steps: give a positive number")
    for runs in groups.values():
        for r in runs:
            total = r.setting.total_steps
            if total % tick_steps:
                raise ValueError(
                    f"{r.directory}: {total:,} env steps is not a whole number of {tick_steps:,}-step ticks"
                )
            if not r.lengths:
                raise ValueError(f"{r.directory}: no episode log (episodes.csv) to redraw at other ticks")
            r.setting = Setting(r.setting.window, total, total // tick_steps)
            r.redraw()


def renormalize_best(groups: dict[str, list[RunLog]], shortest: dict[int, int] | None = None) -> dict[int, float]:
    """Water: redraw every curve divided by the best reward per step (1 / the shortest
    completed episode) over all runs of its map in ``groups``; returns the best per map.

    Args:
        groups: The runs, by learner.
        shortest: Known shortest completed episodes by map (env steps), for example from
            runs not in the report: a map's normaliser is the best of these and its runs'
            (``rm_benchmark.py --shortest 1:38,2:36``), so that reports on different sets
            of runs divide by the same best.

    Raises:
        ValueError: A known shortest episode that is not a positive number of steps.

    """
    best: dict[int, float] = {}
    for m, steps in (shortest or {}).items():
        if steps <= 0:
            raise ValueError(f"map {m}: a shortest episode of {steps} env steps; give a positive number")
        best[m] = 1.0 / steps
    for runs in groups.values():
        for r in runs:
            done = [n for n, w in zip(r.lengths, r.rewards, strict=True) if w > 0 and n > 0]
            if done:
                best[r.map] = max(best.get(r.map, 0.0), 1.0 / min(done))
    for runs in groups.values():
        for r in runs:
            r.optimal = best.get(r.map, 1.0)
            r.redraw()
    return best


@dataclass
class LearnerResult:
    """One learner's pooled runs."""

    name: str
    runs: list[RunLog]
    rows: list[tuple[float, float, float, float]]
    """Per tick: thousands of steps, p25, median, p75."""

    @property
    def reach(self) -> dict[str, float | None]:
        """Env steps where the median first reaches 0.9 and 0.95 (None: never)."""
        return {str(lv): first_reaching(self.rows, lv) for lv in (0.9, 0.95)}

    def finals_by_map(self, steps: int | None = None) -> list[list[float]]:
        """The runs' values at ``steps`` (None: final), one list per map."""
        by_map: dict[int, list[float]] = {}
        for r in self.runs:
            by_map.setdefault(r.map, []).append(r.at(steps))
        return [by_map[m] for m in sorted(by_map)]

    def iqm(self):
        """``(iqm, low, high)`` of the final values (rliable), or None without rliable."""
        return iqm_interval(self.finals_by_map())


def summarize(name: str, runs: Sequence[RunLog]) -> LearnerResult:
    """Pool ``runs`` (one budget) into a :class:`LearnerResult`.

    Raises:
        ValueError: For runs with different budgets or windows, no runs, or no tick
            every run reached.

    """
    if not runs:
        raise ValueError(f"{name}: no finished runs")
    setting = runs[0].setting
    if any(r.setting != setting for r in runs):
        raise ValueError(f"{name}: the runs were trained with different budgets or windows")
    rows = percentiles([r.curve for r in runs], setting)
    if not rows:
        raise ValueError(f"{name}: no tick of the budget was reached by every run")
    return LearnerResult(name, list(runs), rows)


def published_curves(folder: str | Path, suite: str) -> dict[str, list[tuple[float, float, float, float]]]:
    """The published summaries of ``suite`` (``office-single``, ...) found in ``folder``."""
    out = {}
    for agent in AGENTS:
        path = Path(folder) / f"{suite}-{agent}.txt"
        if path.exists():
            out[agent] = read_summary(path.read_text())
    return out


def table(results: Sequence[LearnerResult], published: dict) -> str:
    """A Markdown table: steps to 0.9 and 0.95 of the median, final percentiles, the
    median's mean over the last tenth of the runs' longest budget (:func:`tail_mean`;
    published curves over the same steps), IQM.
    """

    def fmt(v):
        return "never" if v is None else f"{int(v):,}"

    def tail(rows, end):
        value = tail_mean(rows, end)
        return "" if value is None else f"{value:.3f}"

    budget = max((r.setting.total_steps for res in results for r in res.runs), default=0.0)
    lines = [
        "| curve | runs | median reaches 0.9 | median reaches 0.95 | final p25 / median / p75 "
        "| median, mean over the last 10% of our budget | final IQM [95% CI] |",
        "|---|---|---|---|---|---|---|",
    ]
    for res in results:
        last, iqm = res.rows[-1], res.iqm()
        ci = "" if iqm is None else f"{iqm[0]:.3f} [{iqm[1]:.3f}, {iqm[2]:.3f}]"
        lines.append(
            f"| {res.name} | {len(res.runs)} | {fmt(res.reach['0.9'])} | {fmt(res.reach['0.95'])} | "
            f"{last[1]:.3f} / {last[2]:.3f} / {last[3]:.3f} | {tail(res.rows, budget)} | {ci} |"
        )
    for agent, rows in published.items():
        r9, r95 = (first_reaching(rows, lv) for lv in (0.9, 0.95))
        lines.append(
            f"| published {agent.upper()} | | {fmt(r9)} | {fmt(r95)} | "
            f"{rows[-1][1]:.3f} / {rows[-1][2]:.3f} / {rows[-1][3]:.3f} | {tail(rows, budget)} | |"
        )
    return "\n".join(lines)


def median_at(rows: Sequence[tuple[float, float, float, float]], steps: int) -> float | None:
    """The median of the last tick at or before ``steps`` env steps (None: no tick yet)."""
    before = [r[2] for r in rows if round(r[0] * 1000) <= steps]  # ticks are thousands: 261.6 * 1000 > 261,600
    return before[-1] if before else None


def at_table(results: Sequence[LearnerResult], published: dict, steps: Sequence[int]) -> str:
    """Markdown tables at the given env steps: each learner's median (published curves
    too), then every run's value (its last tick at or before the steps; 0 before the
    first), by learner, map and run directory.
    """

    def fmt(v):
        return "" if v is None else f"{v:.3f}"

    head = " | ".join(f"{s:,}" for s in steps)
    lines = [f"| median at env steps | runs | {head} |", "|---|---|" + "---|" * len(steps)]
    curves = [(res.name, len(res.runs), res.rows) for res in results]
    curves += [(f"published {agent.upper()}", "", rows) for agent, rows in published.items()]
    for name, n, rows in curves:
        count = f" {n} " if n else " "
        lines.append(f"| {name} |{count}| " + " | ".join(fmt(median_at(rows, s)) for s in steps) + " |")
    lines += ["", f"| run | map | {head} |", "|---|---|" + "---|" * len(steps)]
    for res in results:
        per_directory = Counter(r.directory for r in res.runs)
        for r in sorted(res.runs, key=lambda r: (r.map, str(r.directory), r.run)):
            name = f"{res.name}: {r.directory.name}" + (f" run {r.run}" if per_directory[r.directory] > 1 else "")
            lines.append(f"| {name} | {r.map} | " + " | ".join(f"{r.at(s):.3f}" for s in steps) + " |")
    return "\n".join(lines)


OUR_COLOURS = ("black", "dimgray", "saddlebrown", "purple", "darkcyan", "olive", "navy", "deeppink")
"""Our learners' colours, none of matplotlib's first four (the published curves'); past
eight the colours repeat with dashed, then dotted lines."""


def our_style(i: int) -> tuple[str, str]:
    """The colour and line style of our ``i``-th learner in :func:`plot_curves`
    (distinct for the first 24).
    """
    return OUR_COLOURS[i % len(OUR_COLOURS)], ("-", "--", ":")[(i // len(OUR_COLOURS)) % 3]


def plot_curves(
    results: Sequence[LearnerResult], published: dict, path: str | Path, title: str, xmax: float | None = None
) -> tuple[float, float]:
    """Our medians with 25-75% bands over the published medians and bands, one axis.

    Args:
        results: Our learners.
        published: The published curves by agent (:func:`published_curves`).
        path: The PNG to write.
        title: The figure's title.
        xmax: Draw env steps 0 to ``xmax`` only (None: everything, the published budget
            included), to look at runs much shorter than the published ones.

    Returns:
        The env steps the x-axis spans.

    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for agent, rows in published.items():
        x = [r[0] * 1000 for r in rows]
        ax.plot(x, [r[2] for r in rows], lw=1.2, label=f"published {agent.upper()}")
        ax.fill_between(x, [r[1] for r in rows], [r[3] for r in rows], alpha=0.12)
    for i, res in enumerate(results):
        x = [r[0] * 1000 for r in res.rows]
        colour, style = our_style(i)
        ax.plot(x, [r[2] for r in res.rows], color=colour, ls=style, lw=2, label=f"deepqsq {res.name} (median)")
        ax.fill_between(x, [r[1] for r in res.rows], [r[3] for r in res.rows], color=colour, alpha=0.18)
    ax.set_xlabel("env steps")
    ax.set_ylabel("reward per step / optimal")
    top = max([1.0] + [r[3] for res in results for r in res.rows] + [r[3] for rows in published.values() for r in rows])
    ax.set_ylim(0, max(1.1, 1.03 * top))  # values above 1 beat the normaliser (an ε-greedy optimum): keep them in view
    ax.axhline(1.0, color="grey", lw=0.6, ls=":")
    if xmax is not None:
        ax.set_xlim(0, xmax)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    span = ax.get_xlim()
    plt.close(fig)
    return span


def plot_profiles(results: Sequence[LearnerResult], path: str | Path, title: str, steps: int | None = None) -> bool:
    """Performance profiles (rliable, 95% bootstrap bands) of the runs' values at
    ``steps`` env steps (None: the final values); False when rliable is not installed.
    """
    try:
        from rliable import library as rly
        from rliable import plot_utils
    except ImportError:
        return False
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    taus = np.linspace(0.0, 1.1, 45)
    scores = {}
    for res in results:
        per_map = res.finals_by_map(steps)
        width = max(len(f) for f in per_map)
        scores[res.name] = np.stack([np.resize(np.asarray(f, float), width) for f in per_map], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        profiles, cis = rly.create_performance_profile(scores, taus, reps=500)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    when = "final" if steps is None else f"at {steps:,} steps:"
    plot_utils.plot_performance_profiles(
        profiles, taus, performance_profile_cis=cis, ax=ax, xlabel=rf"{when} reward per step / optimal ($\tau$)"
    )
    ax.set_title(title)
    ax.legend(ax.get_lines()[: len(results)], [r.name for r in results], fontsize=7, loc="lower left")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
