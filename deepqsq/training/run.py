"""From a configuration to a finished run directory: the ``deepqsq train`` pipeline.

:func:`prepare` validates everything that can be wrong with the input (config,
environment, formula, propositions, unsafe labels) before anything is written;
:func:`train` then runs the trainer, writes ``summary.json`` and the plots.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from deepqsq.config import Config, dump_yaml, from_dict
from deepqsq.errors import ConfigError
from deepqsq.io import write_json_atomic

if TYPE_CHECKING:
    from deepqsq.training.callbacks import Callback


@dataclass
class Prepared:
    """Everything a run needs, validated."""

    config: Config
    env: Any
    model: Any
    task: Any
    runner: Any


def _formula(config: Config, view) -> str:
    if config.task.name is not None:
        from deepqsq.tasks import get_task

        if config.task.formula is not None:
            raise ConfigError(
                f"task.name = {config.task.name!r} and task.formula are both set; a registered task brings its formula"
            )
        return get_task(config.task.name).formula
    if config.task.formula is not None:
        return config.task.formula
    if view.default_formula is None:
        raise ConfigError(f"task.formula is required for environment {config.env.id!r}")
    return view.default_formula


def prepare(config: Config, env: Any = None) -> Prepared:
    """Build env, task and runner from a validated config.

    Args:
        config: The configuration.
        env: A made environment to use instead of making ``config.env.id`` (the
            model classes of :mod:`deepqsq.agents` pass a user's own object here;
            ``config.env.id`` then only names it in messages and summaries).

    Raises:
        ConfigError, EnvError, FormulaError, ModelError, LayoutError: bad input, named.

    """
    from deepqsq.contract import describe
    from deepqsq.envspec import make_env, require_model, undeclared
    from deepqsq.explore import Schedule, make_selector
    from deepqsq.product import Task
    from deepqsq.training.learners import build_learner, learner_spec

    spec = learner_spec(config.agent.kind)
    if env is None:
        env = make_env(config.env.id, config.env.kwargs)
    view = describe(env)
    if not spec.box_actions and type(getattr(env, "action_space", None)).__name__ == "Box":
        raise ConfigError(
            f"environment {config.env.id!r} has a Box action space: agent.kind: {config.agent.kind} needs discrete "
            "actions (agent.kind: ppo has a Gaussian head for continuous ones)"
        )
    model = require_model(env, config.env.id) if spec.needs_model else view.model
    if not spec.label_noise and view.label_noise > 0:
        raise ConfigError(
            f"environment {config.env.id!r} has label_noise {view.label_noise}: noisy safety labels are "
            f"simulated by the tabular learner only (agent.kind: {config.agent.kind} does not honour them)"
        )
    if model is not None and config.train.eval_episodes != type(config.train)().eval_episodes:
        raise ConfigError(
            f"train.eval_episodes = {config.train.eval_episodes} is not used: environment {config.env.id!r} has an "
            "exact model and is evaluated exactly (Monte Carlo rollouts are for environments without one)"
        )
    if config.train.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ConfigError(
                'train.tensorboard: the tensorboard package is not installed (pip install "deepqsq[tensorboard]")'
            ) from None
    t = config.task
    task = Task(
        _formula(config, view),
        r_F=t.r_F,
        gamma_F=t.gamma_F,
        shaping=t.shaping,
        on_violation=t.on_violation,
        on_accept=t.on_accept,
        unsafe=t.unsafe,
        max_automaton_states=t.max_automaton_states,
    )
    produced = model.propositions if model is not None else view.label_names
    produced = None if produced is None else frozenset(produced)
    if model is not None and model.declared is not None:
        # A model file declares its labels: an undeclared name is a typo; a declared label
        # that holds nowhere is the model's answer (a warning, as in ``deepqsq pmax``).
        for what, names in (("task.formula", task.ldgba.aps), ("task.unsafe", task.unsafe)):
            unknown = undeclared(model, names, config.env.id)
            if unknown:
                raise ConfigError(f"{what} uses {unknown}")
        never = task.check_propositions(produced)
        if never:
            warnings.warn(
                f"the environment never produces {', '.join(never)} (declared by {config.env.id!r}, used by the task)",
                stacklevel=2,
            )
    elif produced is not None:  # a generic env that declares no label_names is taken on trust
        missing = sorted(set(task.ldgba.aps) - produced)
        if missing:
            raise ConfigError(
                f"task.formula uses {', '.join(missing)}, which environment {config.env.id!r} never produces"
            )
        bad_unsafe = sorted(set(task.unsafe) - produced)
        if bad_unsafe:
            raise ConfigError(f"task.unsafe label {bad_unsafe[0]!r} does not occur in environment {config.env.id!r}")
    e = config.explore
    episodes = config.train.episodes
    schedule = Schedule(e.schedule, e.start, e.end, e.decay_episodes or episodes)
    options = {}
    if e.kind == "quantum":
        if config.quantum.method == "circuit":
            raise ConfigError(
                "quantum.method: circuit runs one simulator shot per selection (about 1.5 ms); tabular training "
                "samples the same distribution from the exact tables: use quantum.method: exact"
            )
        options = {"p_meas": config.quantum.p_meas, "resolution": config.quantum.resolution}
    selector = make_selector(e.kind, schedule, **options)
    runner = build_learner(config.agent.kind, env, view, model, task, config, selector)
    return Prepared(config=config, env=env, model=model, task=task, runner=runner)


def summarize(prep: Prepared, progress, interrupted: bool = False, evaluation=None) -> dict[str, Any]:
    """The summary of a (possibly partial) run, with the final evaluation when complete
    (:meth:`deepqsq.training.evaluation.Evaluation.final`; a private ``_pmax_per_state``
    entry carries Pmax per model state to the plots).
    """
    from deepqsq.training.evaluation import Evaluation, training_totals

    c = prep.config
    totals = training_totals(progress.rows, prep.runner.runs) if progress.rows else {}
    summary: dict[str, Any] = {
        "env": c.env.id,
        "formula": prep.task.ldgba.formula,
        "runs": c.train.runs,
        "episodes": c.train.episodes,
        "episodes_done": progress.episode - 1 if not progress.done else c.train.episodes,
        "steps_per_episode": c.train.steps_per_episode,
        "interrupted": interrupted,
        **totals,
        "wall_time_s": progress.wall_time,
        "env_steps_per_s": (totals.get("env_steps", 0) / progress.wall_time) if progress.wall_time > 0 else 0.0,
    }
    per_state = None
    if not interrupted:
        t0 = time.perf_counter()
        entries, per_state = (evaluation or Evaluation(prep.runner, c)).final()
        summary.update(entries)
        summary["evaluation_time_s"] = time.perf_counter() - t0
    summary["_pmax_per_state"] = per_state
    return summary


def train(
    config: Config | Prepared,
    out_dir: str | Path,
    progress: bool = True,
    resume: dict | None = None,
    callbacks: Sequence[Callback] = (),
) -> dict[str, Any]:
    """Train, evaluate, write the run directory; returns the summary.

    Args:
        config: The validated configuration (or what :func:`prepare` made of it).
        out_dir: The run directory.
        progress: Show a progress bar.
        resume: A checkpoint from :meth:`Trainer.read_checkpoint` to continue from.
        callbacks: :class:`~deepqsq.training.callbacks.Callback` objects (with
            ``train.tensorboard`` a :class:`~deepqsq.training.callbacks.TensorBoardLogger`
            is added).

    Raises:
        Interrupted: On Ctrl-C, after writing the checkpoint, metrics and a partial summary.

    """
    from deepqsq.training.callbacks import RunInfo, TensorBoardLogger
    from deepqsq.training.evaluation import COLUMNS, Evaluation
    from deepqsq.training.plots import write_all
    from deepqsq.training.trainer import Interrupted, Trainer

    prep = config if isinstance(config, Prepared) else prepare(config)
    config = prep.config
    out = Path(out_dir)
    callbacks = list(callbacks)
    if config.train.tensorboard:
        callbacks.append(TensorBoardLogger())
    evaluation = Evaluation(prep.runner, config)
    tr = Trainer(
        prep.runner,
        config.train.episodes,
        config.train.steps_per_episode,
        out,
        dump_yaml(config),
        checkpoint_every=config.train.checkpoint_every,
        progress=progress,
        callbacks=callbacks,
        evaluate=evaluation.periodic,
        eval_every=config.train.eval_every,
        evaluation_columns=COLUMNS,
        info=None,
    )
    if resume is not None:
        tr.restore(resume)
    tr.info = RunInfo(config=config, out_dir=out, learner=prep.runner, first_episode=tr.progress.episode)
    try:
        if not tr.progress.done:
            tr.run()
    except Interrupted:
        summary = summarize(prep, tr.progress, interrupted=True)
        summary.pop("_pmax_per_state")
        write_json_atomic(out / "summary.json", summary)
        raise
    summary = summarize(prep, tr.progress, evaluation=evaluation)
    pmax_per_state = summary.pop("_pmax_per_state")
    if config.benchmark.metric == "rm":
        _write_benchmark_metric(prep, tr.progress, out, summary)
    if config.train.plots:
        summary["plots"] = write_all(
            out,
            prep.env,
            prep.runner,
            prep.task,
            tr.progress.rows,
            pmax_per_state,
            config.train.steps_per_episode,
            evaluations=tr.progress.evaluations,
        )
    write_json_atomic(out / "summary.json", summary)
    for cb in callbacks:
        cb.on_training_end(summary)
    return summary


def _write_benchmark_metric(prep: Prepared, progress, out: Path, summary: dict[str, Any]) -> None:
    """``benchmark.metric: rm``: ``normalized.csv`` (tick, run, value) and the summary's
    ``normalized_reward``, ``steps_to_normalized``, ``median_steps_to_normalized`` and
    ``normalized_optimal``.
    """
    from deepqsq.benchmarks.rm_metric import benchmark_metric
    from deepqsq.envspec import exact_model
    from deepqsq.io import csv_text, write_text_atomic

    m = benchmark_metric(
        prep.config, prep.model if prep.model is not None else exact_model(prep.env), progress.episode_log
    )
    tick = m["setting"]["total_steps"] / m["setting"]["ticks"]
    rows = [
        [int(round((i + 1) * tick)), run, v]
        for run, c in enumerate(m["curves"])
        for i, v in enumerate(c)
        if v is not None
    ]
    write_text_atomic(out / "normalized.csv", csv_text(("env_steps", "run", "normalized_reward"), rows))
    summary["normalized_optimal"] = m["optimal"]
    summary["normalized_setting"] = m["setting"]
    summary["normalized_reward"] = m["normalized_reward"]
    summary["steps_to_normalized"] = m["steps_to_normalized"]
    summary["median_steps_to_normalized"] = m["median_steps_to_normalized"]


def config_from_checkpoint(blob: dict) -> Config:
    """The configuration stored in a checkpoint."""
    import yaml

    return from_dict(yaml.safe_load(blob["config"]))


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable summary."""
    lines = [
        f"env {summary['env']}   formula {summary['formula']}",
        f"runs {summary['runs']} x {summary['episodes']} episodes x {summary['steps_per_episode']} steps: "
        f"{summary.get('env_steps', 0):,} env steps in {summary['wall_time_s']:.1f} s "
        f"({summary['env_steps_per_s']:,.0f} / s)",
    ]
    if "unsafe_visits" in summary:
        s = summary["unsafe_visits_stats"]
        spread = f"(min {s['min']:.0f}, max {s['max']:.0f})"
        lines.append(f"unsafe visits per run: mean {s['mean']:.1f} {spread} {summary['unsafe_visits']}")
    if "pmax" in summary:
        sats = ", ".join(f"{v:.4f}" for v in summary["policy_satisfaction"])
        lines.append(f"Pmax {summary['pmax']:.6f}; greedy policy satisfaction per run: {sats}")
        if "safe_policy_satisfaction" in summary:
            safe = ", ".join(f"{v:.4f}" for v in summary["safe_policy_satisfaction"])
            lines.append(f"safe greedy policy (argmax Q + beta Q_s) satisfaction per run: {safe}")
        lines.append(f"value error max_s |U(s,q0) - Pmax(s)|: {summary['value_error_max']:.4f}")
    for prefix, name in (("", "greedy"), ("safe_", "safe greedy")):
        m = summary.get(f"{prefix}monte_carlo_mean")
        if m is not None:
            lines.append(
                f"Monte Carlo ({name}, 1,000 episodes of {summary['steps_per_episode']} steps): P(no violation) "
                f"{m['p_no_violation']:.3f}, P(round before violation) {m['p_round_before_violation']:.3f}, "
                f"mean rounds {m['mean_rounds']:.2f}"
            )
    if "max_expected_rounds" in summary:
        h = summary["horizon_metrics_mean"]["horizon"]
        lines.append(f"best possible within H={h} steps: E[rounds] {summary['max_expected_rounds']:.3f}")
    for prefix, name in (("", "greedy"), ("safe_", "safe greedy")):
        h = summary.get(f"{prefix}horizon_metrics_mean")
        if h is not None:
            lines.append(
                f"{name} policy within H={h['horizon']} steps: P(no violation) {h['p_no_violation']:.4f}, "
                f"E[rounds] {h['expected_rounds']:.3f}, P(round before violation) {h['p_round_before_violation']:.4f}"
            )
    words = plain_words(summary)
    if words:
        lines.append("In plain words: " + " ".join(words))
    return "\n".join(lines)


VALUES_CLOSE = 0.05
"""The value error below which the summary says the learned values match Pmax."""


def plain_words(summary: dict[str, Any]) -> list[str]:
    """What the summary's numbers mean, in a few sentences for a newcomer.

    The learned policy is the greedy one (``argmax_u Q``, the policy Algorithm 1
    learns); it is called optimal in a run when its exact satisfaction probability is
    within the evaluation's precision (at least 1e-6) of Pmax. Where the summary has
    horizon metrics (tasks with rounds, or Pmax = 0) the sentence is about expected
    rounds against the best possible.
    """
    lines = []
    if "pmax" in summary and not summary.get("pmax_is_zero"):
        pmax, err = summary["pmax"], summary["value_error_max"]
        if err <= VALUES_CLOSE:
            lines.append(f"The learned values match the exact Pmax within {err:.4f} in every start cell.")
        else:
            lines.append(
                f"The learned values are off the exact Pmax by up to {err:.2f} (they have not converged; "
                "the policy they rank can still be optimal)."
            )
        sats = summary["policy_satisfaction"]
        tol = [max(1e-6, p) for p in summary.get("policy_satisfaction_precision", [0.0] * len(sats))]
        optimal = sum(pmax - v <= t for v, t in zip(sats, tol, strict=True))
        worst = pmax - min(sats)
        if optimal == len(sats):
            lines.append(f"The learned policy is optimal in every run: it meets the task with probability {pmax:.4f}.")
        else:
            lines.append(
                f"The learned policy is optimal in {optimal} of {len(sats)} runs; the worst meets the task with "
                f"probability {min(sats):.4f}, {worst:.4f} below Pmax {pmax:.4f}."
            )
    elif summary.get("pmax_is_zero"):
        lines.append("Pmax is 0: every policy fails this task eventually; the numbers above count finite episodes.")
    best = summary.get("max_expected_rounds")
    h = summary.get("horizon_metrics_mean")
    if best and h is not None:
        lines.append(
            f"Within {h['horizon']} steps the learned policy completes {h['expected_rounds']:.2f} rounds of the task "
            f"on average (runs' mean), {h['expected_rounds'] / best:.1%} of the best possible {best:.2f}, and stays "
            f"safe with probability {h['p_no_violation']:.3f}."
        )
    return lines


def dumps(summary: dict[str, Any]) -> str:
    """The summary as JSON text."""
    return json.dumps(summary, indent=2)
