"""Figures of a training run (PNG, headless), after the paper's.

* ``value_maps.png`` (Figs. 7, 9a, 10): run 0's state values ``max_u Q(s, e, u)`` per
  live E-LDGBA state, with greedy-action arrows (ε for an ε-action), next to the exact
  Pmax per cell;
* ``safety_maps.png`` (Figs. 8, 9b): state safety ``V_s`` and the maximal action
  safety ``max_a Q_s`` of run 0;
* ``unsafe_visits.png`` (Fig. 11): unsafe visits per episode, mean over runs with the
  min-max band, and their running total;
* ``learning_curve.png``: value at the start state and return per episode;
* ``satisfaction.png`` (with ``train.eval_every``): the greedy policies' exact
  satisfaction (or Monte Carlo success and unsafe visits) against env steps;
* ``trajectories.png`` (Figs. 12-13): greedy trajectories of the first runs from the
  start, until the first completed round (or a step cap).

Grid maps need a grid environment (``grid_geometry()`` of :mod:`deepqsq.contract`); the curves are drawn
for every environment.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import deepqsq.learners.evaluation as learner_eval
from deepqsq.figures import pyplot as _plt
from deepqsq.figures import save_png as _save

ARROWS = {0: (0, -0.35), 1: (0, 0.35), 2: (-0.35, 0), 3: (0.35, 0)}  # up, down, left, right (dx, dy)


def _grid_of(geo, values: np.ndarray) -> np.ndarray:
    grid = np.full((geo.rows, geo.cols), np.nan)
    for s, (r, c) in enumerate(geo.cells):
        grid[r, c] = values[s]
    return grid


def _heat(ax, geo, values: np.ndarray, title: str, vmin=0.0, vmax=1.0, annotate=True) -> None:
    grid = _grid_of(geo, values)
    ax.imshow(grid, vmin=vmin, vmax=vmax, cmap="viridis")
    lay = geo
    for s, (r, c) in enumerate(geo.cells):
        labels = ",".join(sorted(lay.labels[r * lay.cols + c]))
        if annotate and lay.rows * lay.cols <= 144:
            ax.text(c, r + 0.3, f"{values[s]:.2f}", ha="center", va="center", fontsize=7, color="w")
        if labels and lay.rows * lay.cols <= 144:
            ax.text(
                c,
                r - 0.3,
                labels + ("*" if lay.absorbing[r, c] else ""),
                ha="center",
                va="center",
                fontsize=6,
                color="orange",
            )
    for r, c in zip(*np.nonzero(lay.obstacle), strict=True):
        ax.add_patch(_plt().Rectangle((c - 0.5, r - 0.5), 1, 1, color="k"))
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])


VALUE_MAP_LEGEND = (
    "Panels: stage of the task (goals still to visit); colour, number: learned value U(s), about the chance "
    "of success (exact: Pmax); arrows: greedy move; ε: commit to a goal; *: absorbing"
)
"""The one-line legend under the value maps."""


def value_maps(geo, model, runner, task, pmax_per_state: np.ndarray | None, path: Path) -> None:
    """Fig. 7 / 9a / 10 analogue for run 0 (``geo``: the grid's :class:`~deepqsq.contract.GridGeometry`)."""
    plt = _plt()
    auto = task.automaton
    values = learner_eval.state_values(runner)[0]  # (S, E)
    greedy = learner_eval.greedy_table(runner)  # (S, E)
    live = [e for e in range(auto.n_states) if not auto.sink[e]]
    panels = len(live) + (pmax_per_state is not None)
    cols = min(panels, 4)
    rows = (panels + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
    n_env = model.n_actions
    words = [auto.describe(e) for e in live]
    for i, e in enumerate(live):
        ax = axes.flat[i]
        title = words[i] if words.count(words[i]) == 1 else f"{words[i]} [{auto.name(e)}]"
        _heat(ax, geo, values[:, e], title)
        best = greedy[:, e]
        for s, (r, c) in enumerate(geo.cells):
            if geo.absorbing[r, c]:
                continue
            a = int(best[s])
            if a >= n_env:
                ax.text(c, r, "ε", ha="center", va="center", color="r", fontsize=9)
            elif a in ARROWS:
                dx, dy = ARROWS[a]
                ax.arrow(c - dx / 2, r - dy / 2, dx, dy, head_width=0.15, color="r", length_includes_head=True)
    if pmax_per_state is not None:
        _heat(axes.flat[len(live)], geo, pmax_per_state, "exact Pmax(s): best chance")
    for ax in axes.flat[panels:]:
        ax.axis("off")
    fig.suptitle(f"learned values and greedy policy (run 0): {task.ldgba.formula}", fontsize=9)
    fig.text(0.5, 0.005, VALUE_MAP_LEGEND, ha="center", va="bottom", fontsize=7, wrap=True)
    fig.tight_layout(rect=(0, 0.05, 1, 0.95))
    _save(fig, path)


def safety_maps(geo, runner, path: Path) -> bool:
    """Fig. 8 / 9b analogue for run 0 (False when the runner has no safety values)."""
    tables = learner_eval.safety_tables(runner)
    if tables is None:
        return False
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(6.4, 3.0))
    vs, qs = tables
    _heat(axes[0], geo, vs, "state safety V_s(s) (Eq. 19)")
    _heat(axes[1], geo, qs, "max_a Q_s(s, a)")
    _save(fig, path)
    return True


def _smooth(data: np.ndarray, window: int) -> np.ndarray:
    """Moving average along the last axis (``window`` episodes, shorter at the start)."""
    if window <= 1:
        return data
    c = np.cumsum(data, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    n = np.minimum(np.arange(1, data.shape[-1] + 1), window)
    return out / n


def _band(ax, x, data, label):
    mean = data.mean(axis=0)
    ax.plot(x, mean, label=label, lw=1)
    ax.fill_between(x, data.min(axis=0), data.max(axis=0), alpha=0.25)


def curves(rows: list[list], runs: int, out: Path) -> None:
    """Unsafe visits (Fig. 11) and the learning curve."""
    from deepqsq.training.trainer import column

    plt = _plt()
    if not rows:
        return
    run = column(rows, "run").astype(int)
    episode = column(rows, "episode").astype(int)
    episodes = int(episode.max())

    def per_run(name: str) -> np.ndarray:
        m = np.zeros((runs, episodes))
        m[run, episode - 1] = column(rows, name)
        return m

    x = np.arange(1, episodes + 1)
    window = max(1, episodes // 100)
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.2), gridspec_kw={"wspace": 0.3})
    unsafe = per_run("unsafe_visits")
    _band(axes[0], x, _smooth(unsafe, window), "per episode")
    axes[0].set_xlabel("episode")
    axes[0].set_ylabel(f"unsafe visits per episode ({window}-episode mean)" if window > 1 else "unsafe visits")
    axes[0].set_title(f"unsafe visits (mean and min-max over {runs} runs)", fontsize=9)
    _band(axes[1], x, np.cumsum(unsafe, axis=1), "cumulative")
    axes[1].set_xlabel("episode")
    axes[1].set_ylabel("unsafe visits so far")
    _save(fig, out / "unsafe_visits.png")
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.2), gridspec_kw={"wspace": 0.3})
    _band(axes[0], x, per_run("value_start"), "U(x0)")
    axes[0].set_title("value at the start state, max_u Q(x0, u)", fontsize=9)
    axes[0].set_xlabel("episode")
    _band(axes[1], x, _smooth(per_run("return"), window), "return")
    axes[1].set_title("return per episode", fontsize=9)
    axes[1].set_xlabel("episode")
    _save(fig, out / "learning_curve.png")


def trajectories(geo, model, runner, task, steps: int, path: Path, runs: int = 2) -> None:
    """Figs. 12-13 analogue: greedy trajectories from the start state."""
    plt = _plt()
    start = int(model.start_states[0])
    fig, axes = plt.subplots(1, min(runs, runner.runs), figsize=(3.6 * min(runs, runner.runs), 3.4), squeeze=False)
    for i, ax in enumerate(axes.flat):
        traj = learner_eval.greedy_trajectory(runner, i, start, steps, seed=i)
        cells = np.array([geo.cells[s if s >= 0 else -2 - s] for s in traj], dtype=float)
        _heat(ax, geo, np.zeros(model.n_states), f"greedy trajectory, run {i}", annotate=False)
        ax.plot(cells[:, 1], cells[:, 0], "-", color="r", lw=1.2, alpha=0.8)
        ax.plot(cells[0, 1], cells[0, 0], "o", color="w")
    _save(fig, path)


def satisfaction_curve(evaluations: list[dict], runs: int, path: Path) -> None:
    """Periodic evaluations against env steps, one colour per run: exact satisfaction
    and expected rounds within the episode length (with Pmax and the best possible),
    or Monte Carlo success and unsafe visits.
    """
    plt = _plt()
    exact = evaluations[0]["method"] == "exact"
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), squeeze=False)
    left, right = axes[0]
    for r in range(runs):
        mine = [e for e in evaluations if e["run"] == r]
        x = [e["env_steps"] for e in mine]
        if exact:
            left.plot(x, [e["satisfaction"] for e in mine], "-o", ms=3, color=f"C{r}", label=f"run {r}: argmax Q")
            right.plot(x, [e["expected_rounds"] for e in mine], "-o", ms=3, color=f"C{r}", label=f"run {r}: argmax Q")
            if not np.isnan([e["safe_satisfaction"] for e in mine]).all():
                kw = {"ms": 3, "color": f"C{r}", "label": f"run {r}: argmax Q + beta Q_s"}
                left.plot(x, [e["safe_satisfaction"] for e in mine], "--s", **kw)
                right.plot(x, [e["safe_expected_rounds"] for e in mine], "--s", **kw)
        else:
            for prefix, style, name in (("mc_", "-o", "argmax Q"), ("mc_safe_", "--s", "argmax Q + beta Q_s")):
                y = [e[f"{prefix}p_round_before_violation"] for e in mine]
                if not np.isnan(y).all():
                    kw = {"ms": 3, "color": f"C{r}", "label": f"run {r}: {name}"}
                    left.plot(x, y, style, **kw)
                    right.plot(x, [e[f"{prefix}mean_unsafe_visits"] for e in mine], style, **kw)
    refs = (evaluations[0]["pmax"], evaluations[0]["max_expected_rounds"]) if exact else None
    finish_satisfaction(fig, left, right, path, refs, "unsafe visits per greedy episode")


def finish_satisfaction(fig, left, right, path: Path, refs: tuple[float, float] | None, mc_right: str) -> None:
    """Reference lines, labels and legends of a two-panel satisfaction figure, then save.

    Args:
        fig, left, right: The figure and its panels (satisfaction left, rounds right).
        path: Where to write it.
        refs: ``(Pmax, best expected rounds)`` for exact evaluations, None for Monte Carlo.
        mc_right: The right panel's label under Monte Carlo.

    """
    if refs is not None:
        pmax_value, best = refs
        left.axhline(pmax_value, color="k", lw=0.8, ls=":", label="Pmax")
        if math.isfinite(best):
            right.axhline(best, color="k", lw=0.8, ls=":", label="best possible")
        left.set_ylabel("exact satisfaction probability")
        right.set_ylabel("expected rounds within an episode")
    else:
        left.set_ylabel("P(round before violation), Monte Carlo")
        right.set_ylabel(mc_right)
    left.set_ylim(-0.03, 1.03)
    for ax in (left, right):
        ax.set_xlabel("env steps per run")
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def write_all(
    out_dir: Path, env, runner, task, rows, pmax_per_state, steps: int, evaluations: list[dict] | None = None
) -> list[str]:
    """Every figure that applies; returns the file names written."""
    out = Path(out_dir) / "plots"
    out.mkdir(parents=True, exist_ok=True)
    curves(rows, runner.runs, out)
    written = ["unsafe_visits.png", "learning_curve.png"]
    if evaluations:
        satisfaction_curve(evaluations, runner.runs, out / "satisfaction.png")
        written.append("satisfaction.png")
    from deepqsq.contract import describe

    view = describe(env)
    if view.grid is not None and view.model is not None:
        geo, model = view.grid, view.model
        value_maps(geo, model, runner, task, pmax_per_state, out / "value_maps.png")
        written.append("value_maps.png")
        if safety_maps(geo, runner, out / "safety_maps.png"):
            written.append("safety_maps.png")
        cap = min(steps, 4 * (geo.rows + geo.cols))
        trajectories(geo, model, runner, task, cap, out / "trajectories.png")
        written.append("trajectories.png")
    return written
