"""Measure the deep-mode results of docs/deep.md and draw its figures.

Run: python scripts/deep_results.py [--out runs/deep] [--figures docs/figures]
[--only PART ...] [--seeds 3]
[--grid100-steps 1000000] [--grid100-seeds 1]

Parts (each prints a Markdown table):

* ``grid20``: Double DQN on the 20 x 20 slippery grid (``configs/deep/grid20_dqn.yaml``,
  300,800 env steps), plain replay against counterfactual replay; exact satisfaction
  and expected rounds within an episode against env steps (``deep_grid20.png``).
* ``grid100``: the 100 x 100 grid, DQN against tabular QSQ-style learning (Algorithm 1
  with count-based safety values) at equal env steps; exact evaluation of both.
* ``nav``: the continuous navigation world with and without learned safety values at
  equal budgets: unsafe visits during training and the greedy policy's Monte Carlo
  success (``deep_nav.png``).
* ``safety``: on the 20 x 20 grid, the learned ``Q_s`` (transition and safety
  networks) against the tabular MLE ``Q_s`` and the exact one-step safety probability
  from the true model, at equal env steps (``deep_safety.png``).
"""

from __future__ import annotations

import argparse
import csv
import shutil
import time
from pathlib import Path

import numpy as np

from deepqsq.config import load_config
from deepqsq.training.run import prepare, train
from deepqsq.training.trainer import column

ROOT = Path(__file__).resolve().parents[1]
DEEP = ROOT / "configs" / "deep"


def run(config_path: Path | None, name: str, out: Path, overrides: list[str]):
    """Train one config into ``out/name``; returns (summary, prepared run, seconds)."""
    config = load_config(config_path, overrides)
    target = out / name
    if target.exists():
        shutil.rmtree(target)
    prep = prepare(config)
    t0 = time.perf_counter()
    summary = train(prep, target, progress=False)
    return summary, prep, time.perf_counter() - t0, target


def read_evaluations(target: Path) -> list[dict]:
    with (target / "evaluations.csv").open() as fh:
        return [
            {k: (float(v) if v not in ("", "exact", "monte_carlo") else v) for k, v in r.items()}
            for r in csv.DictReader(fh)
        ]


def mean_sd(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3f} ± {v.std(ddof=1):.3f}" if len(v) > 1 else f"{v.mean():.3f}"


# --------------------------------------------------------------------------- grid20
GRID20 = DEEP / "grid20_dqn.yaml"


def tabular_overrides(steps: int, horizon: int) -> list[str]:
    """The grid20 config as a tabular run of ``steps`` env steps (one env per run,
    Algorithm 1 with count-based safety values, constant alpha, the same linear
    exploration over the first 40% of the budget).
    """
    episodes = steps // horizon
    return [
        "agent.kind=tabular",
        "agent.counterfactual=false",  # Algorithm 1 as written (the deep config turns it on)
        "agent.learning_rate=constant",
        "agent.alpha=0.1",
        f"train.steps_per_episode={horizon}",
        f"train.episodes={episodes}",
        f"explore.decay_episodes={max(1, int(0.4 * episodes))}",
    ]


def grid20(out: Path, figures: Path, seeds: int):
    """Returns the prepared counterfactual run (its run 0 feeds the safety part)."""
    variants = {"plain replay": ["agent.counterfactual=false"], "counterfactual replay": ["agent.counterfactual=true"]}
    print(
        "\n| variant | seeds | env steps | Pmax | safe greedy satisfaction | greedy satisfaction "
        "| E[rounds] safe greedy | E[rounds] greedy | best E[rounds] | unsafe visits | time s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    curves, keep = {}, None
    for label, sets in variants.items():
        summary, prep, seconds, target = run(
            GRID20, "grid20-" + label.split()[0], out, [*sets, f"train.runs={seeds}", "train.eval_every=5"]
        )
        curves[label] = read_evaluations(target)
        keep = prep
        s = summary
        safe_rounds = [m["expected_rounds"] for m in s["safe_horizon_metrics"]]
        rounds = [m["expected_rounds"] for m in s["horizon_metrics"]]
        print(
            f"| {label} | {seeds} | {s['env_steps_per_run'][0]:,} | {s['pmax']:.3f} "
            f"| {mean_sd(s['safe_policy_satisfaction'])} | {mean_sd(s['policy_satisfaction'])} "
            f"| {mean_sd(safe_rounds)} | {mean_sd(rounds)} "
            f"| {s['max_expected_rounds']:.2f} | {mean_sd(s['unsafe_visits'])} | {seconds:.0f} |",
            flush=True,
        )
    plot_curves(curves, figures / "deep_grid20.png")
    return keep


def plot_curves(curves: dict[str, list[dict]], path: Path) -> None:
    from deepqsq.training.plots import _plt, _save

    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    for i, (label, rows) in enumerate(curves.items()):
        runs = sorted({int(r["run"]) for r in rows})
        x = np.array(sorted({r["env_steps"] for r in rows if r["run"] == runs[0]}))
        for key, ax, style in (
            ("safe_satisfaction", a, "-"),
            ("satisfaction", a, ":"),
            ("safe_expected_rounds", b, "-"),
            ("expected_rounds", b, ":"),
        ):
            y = np.array([[r[key] for r in rows if r["run"] == k] for k in runs])
            name = f"{label}, {'argmax Q + βQ_s' if key.startswith('safe') else 'argmax Q'}"
            ax.plot(x, y.mean(0), style, color=f"C{i}", label=name)
            if len(runs) > 1:
                ax.fill_between(x, y.min(0), y.max(0), color=f"C{i}", alpha=0.15)
    first = next(iter(curves.values()))[0]
    a.axhline(first["pmax"], color="k", lw=0.8, ls="--", label="Pmax")
    b.axhline(first["max_expected_rounds"], color="k", lw=0.8, ls="--", label="best possible")
    a.set_ylabel("exact satisfaction probability")
    b.set_ylabel("expected rounds within 400 steps")
    for ax in (a, b):
        ax.set_xlabel("env steps per run")
        ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


# -------------------------------------------------------------------------- grid100
def grid100(out: Path, seeds: int, steps: int) -> None:
    horizon = 1000
    env = ["env.kwargs.size=100", f"train.runs={seeds}", "train.plots=false"]
    deep_eps = max(1, steps // (16 * horizon))
    rows = {
        "DQN + learned safety (counterfactual)": run(
            GRID20,
            "grid100-dqn",
            out,
            [
                *env,
                f"train.steps_per_episode={horizon}",
                f"train.episodes={deep_eps}",
                f"explore.decay_episodes={max(1, int(0.4 * deep_eps))}",
                "dqn.buffer_size=300000",
                f"train.eval_every={max(1, deep_eps // 10)}",
            ],
        ),
        "tabular + count safety (Algorithm 1)": run(
            GRID20,
            "grid100-tabular",
            out,
            [*env, *tabular_overrides(steps, horizon), f"train.eval_every={max(1, steps // horizon // 10)}"],
        ),
    }
    print(
        "\n| learner | env steps per run | Pmax | safe greedy satisfaction | greedy satisfaction "
        "| E[rounds] safe greedy | E[rounds] greedy | best E[rounds] | unsafe visits | time s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, (s, _, seconds, _) in rows.items():
        safe_rounds = [m["expected_rounds"] for m in s["safe_horizon_metrics"]]
        rounds = [m["expected_rounds"] for m in s["horizon_metrics"]]
        print(
            f"| {label} | {s['env_steps_per_run'][0]:,} | {s['pmax']:.4f} | {mean_sd(s['safe_policy_satisfaction'])} "
            f"| {mean_sd(s['policy_satisfaction'])} | {mean_sd(safe_rounds)} | {mean_sd(rounds)} "
            f"| {s['max_expected_rounds']:.2f} | {mean_sd(s['unsafe_visits'])} | {seconds:.0f} |",
            flush=True,
        )
    for label, (_, _, _, target) in rows.items():
        curve = [(int(r["env_steps"]), r["safe_expected_rounds"]) for r in read_evaluations(target) if r["run"] == 0]
        print(
            f"{label}, run 0, E[rounds] of argmax Q + βQ_s against env steps: "
            + ", ".join(f"{n:,}: {v:.2f}" for n, v in curve)
        )


# ------------------------------------------------------------------------------ nav
def nav(out: Path, figures: Path, seeds: int) -> None:
    print(
        "\n| variant | policy | seeds | env steps | unsafe visits in training | P(round before violation) "
        "| mean rounds | P(no violation) | time s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    targets = {}
    for label, name in (("without safety values", "nav_dqn"), ("with learned safety values", "nav_dqn_safe")):
        s, _, seconds, target = run(DEEP / f"{name}.yaml", name, out, [f"train.runs={seeds}"])
        for prefix, policy in (("", "argmax Q"), ("safe_", "argmax Q + βQ_s")):
            mc = s.get(f"{prefix}monte_carlo")
            if mc is None:
                continue
            print(
                f"| {label} | {policy} | {seeds} | {s['env_steps_per_run'][0]:,} | {mean_sd(s['unsafe_visits'])} "
                f"| {mean_sd([m['p_round_before_violation']['estimate'] for m in mc])} "
                f"| {mean_sd([m['mean_rounds'] for m in mc])} "
                f"| {mean_sd([m['p_no_violation']['estimate'] for m in mc])} "
                f"| {seconds:.0f} |"
            )
        targets[label] = target
    plot_nav(targets, figures / "deep_nav.png")


def plot_nav(targets: dict[str, Path], path: Path) -> None:
    """Unsafe visits during training, running total per run: mean and min-max band."""
    from deepqsq.training.plots import _plt, _save

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for i, (label, target) in enumerate(targets.items()):
        rows = [[float(x) for x in line.split(",")] for line in (target / "metrics.csv").read_text().splitlines()[1:]]
        run, un = column(rows, "run").astype(int), column(rows, "unsafe_visits")
        totals = np.array([np.cumsum(un[run == r]) for r in np.unique(run)])  # (runs, episodes)
        x = np.arange(1, totals.shape[1] + 1)
        ax.plot(x, totals.mean(0), color=f"C{i}", label=f"{label} ({len(totals)} runs)")
        ax.fill_between(x, totals.min(0), totals.max(0), color=f"C{i}", alpha=0.15)
    ax.set_xlabel("episode (16 envs x 200 steps)")
    ax.set_ylabel("unsafe visits, running total")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


# --------------------------------------------------------------------------- safety
def exact_one_step(model, unsafe: set[str]) -> np.ndarray:
    """``P(s' safe | s, a)`` from the true model, ``(S, A)``."""
    safe = np.array([not (lab & unsafe) for lab in model.labels], dtype=float)
    flat = np.bincount(
        model.src * model.n_actions + model.act,
        weights=model.prob * safe[model.dst],
        minlength=model.n_states * model.n_actions,
    )
    return flat.reshape(model.n_states, model.n_actions)


def safety(out: Path, figures: Path, deep_prep=None) -> None:
    """Run 0 of ``deep_prep`` (the grid20 part's) or a fresh grid20 run, against a
    tabular run of the same env steps.
    """
    if deep_prep is None:
        _, deep_prep, _, _ = run(GRID20, "safety-dqn", out, ["train.plots=false", "train.runs=1"])
    c = deep_prep.config.train
    steps = c.episodes * c.steps_per_episode * deep_prep.config.dqn.n_envs
    _, tab_prep, _, _ = run(
        GRID20,
        "safety-tabular",
        out,
        ["train.plots=false", "train.runs=1", *tabular_overrides(steps, c.steps_per_episode)],
    )
    model = deep_prep.model
    avail = model.available
    exact = exact_one_step(model, set(deep_prep.task.unsafe))
    learned_safety = deep_prep.runner.state[0].safety
    learned_safety.refresh()
    learned = learned_safety.qs_table
    mle = tab_prep.runner.safety_model(0).tables().qs
    visits = tab_prep.runner.safety.nsa[0]
    print("\n| Q_s estimate | MAE, all pairs | MAE, pairs with >= 20 visits | max error | unsafe-adjacent pairs: MAE |")
    print("|---|---|---|---|---|")
    near = avail & (exact < 1 - 1e-9)
    many = avail & (visits >= 20)
    for label, est in (("learned networks (Eq. 22-23)", learned), ("tabular MLE counts (Eq. 18)", mle)):
        err = np.abs(est - exact)
        print(
            f"| {label} | {err[avail].mean():.4f} | {err[many].mean():.4f} | {err[avail].max():.3f} "
            f"| {err[near].mean():.4f} |"
        )
    print(
        f"(pairs: {int(avail.sum())} available, {int(many.sum())} with >= 20 tabular visits, "
        f"{int(near.sum())} with exact one-step safety < 1)"
    )
    from deepqsq.contract import describe
    from deepqsq.training.plots import _grid_of, _plt, _save

    geo = describe(deep_prep.env).grid
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    for ax, (title, q) in zip(
        axes[:3], (("exact one-step safety", exact), ("tabular MLE", mle), ("learned (networks)", learned)), strict=True
    ):
        v = np.where(avail, q, np.inf).min(axis=1)
        im = ax.imshow(_grid_of(geo, v), vmin=0.5, vmax=1.0, cmap="viridis")
        ax.set_title(f"V_s = min_a Q_s: {title}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=axes[:3], shrink=0.8)
    ax = axes[3]
    ax.scatter(exact[avail], mle[avail], s=4, alpha=0.4, label="tabular MLE")
    ax.scatter(exact[avail], learned[avail], s=4, alpha=0.4, label="learned")
    ax.plot([0, 1], [0, 1], "k--", lw=0.8)
    ax.set_xlabel("exact Q_s(s, a)")
    ax.set_ylabel("estimate")
    ax.legend(fontsize=8)
    _save(fig, figures / "deep_safety.png")


PARTS = ("grid20", "safety", "nav", "grid100")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/deep")
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    ap.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS), help="run these parts only (default: all)")
    ap.add_argument("--seeds", type=int, default=3, help="runs per variant (grid20, grid100, nav)")
    ap.add_argument("--grid100-steps", type=int, default=1_000_000, help="env steps per run on the 100 x 100 grid")
    ap.add_argument("--grid100-seeds", type=int, default=1, help="runs per learner on the 100 x 100 grid")
    args = ap.parse_args()
    out, figures = Path(args.out), Path(args.figures)
    figures.mkdir(parents=True, exist_ok=True)
    prep = None
    if "grid20" in args.only:
        prep = grid20(out, figures, args.seeds)
    if "safety" in args.only:
        safety(out, figures, prep)
    if "nav" in args.only:
        nav(out, figures, args.seeds)
    if "grid100" in args.only:
        grid100(out, args.grid100_seeds, args.grid100_steps)


if __name__ == "__main__":
    main()
