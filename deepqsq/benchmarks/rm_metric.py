"""The Reward Machines benchmark's learning-curve metric, as its export script computes it.

Per training episode of a run (in order, each with its length ``l`` in env steps and
reward ``r``: 1 when the task was done, else 0), the value ``(r / l) / optimal`` is the
episode's reward per step over the optimal one. A window holds the last ``window``
values. The budget is cut into ``ticks`` ticks of ``total_steps / ticks`` steps; when an
episode's end crosses into a later tick, the tick it ends in receives the window's mean
*before* the episode joins the window (so an episode spanning several ticks fills only
the one it ends in), except that an episode ending exactly on a tick boundary joins
first and fills the tick ``(end + l) // tick - 1`` (the published indexing: the tick
ending there when ``l`` is under a tick); the walk stops after an episode whose
``end + l`` reaches the last tick. Where the published script would average an empty
window (it would fail) or fill a tick twice from one run, the tick keeps its first
value. Across runs: the 25th, 50th and 75th percentiles (numpy's linear interpolation)
of the ticks every run filled.

The published constants (:data:`OPTIMAL`) are the optimal reward per step of each task,
estimated by the publishers from ε = 0.1 policies; the windows and budgets are those of
the export script (:data:`SETTINGS`). docs/reward_machines.md says where ours differ.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Setting:
    """One export of the published script: episodes averaged, budget, ticks."""

    window: int
    total_steps: int
    ticks: int


SETTINGS: dict[str, Setting] = {
    "office": Setting(400, 100_000, 100),
    "office-single": Setting(100, 100_000, 100),
    "craft": Setting(1000, 2_000_000, 200),
    "craft-single": Setting(100, 2_000_000, 200),
    "water": Setting(1000, 2_000_000, 200),
    "water-single": Setting(100, 2_000_000, 200),
}
"""The published export's settings per suite (``-single``: the single-task runs)."""

OPTIMAL: dict[str, dict[str, tuple[float, ...]]] = {
    "office": {"M1": (0.07293349939375451, 0.031371219723777224, 0.031344625839253674, 0.028068145364196)},
    "craft": {
        "M0": (
            0.021056896352971022,
            0.02223704553392025,
            0.030381492031773438,
            0.029568570099147824,
            0.028591107021728984,
            0.01698443909619106,
            0.01846431419356979,
            0.022195745620423268,
            0.023432205498423144,
            0.012990580561337057,
        ),  # noqa: E501
        "M1": (
            0.029351862026684234,
            0.08145408101872667,
            0.03686954558213452,
            0.04016888761057505,
            0.02377734567512407,
            0.016688913949401675,
            0.019328533833491517,
            0.026399431925736412,
            0.014480703440661439,
            0.01608448909869953,
        ),  # noqa: E501
        "M2": (
            0.02746240268841621,
            0.03393122229725049,
            0.04673408609871168,
            0.029393211012818346,
            0.020403425533077623,
            0.02156600149255032,
            0.019132586719891882,
            0.025771297783600298,
            0.012038910965727262,
            0.016267593882624505,
        ),  # noqa: E501
        "M3": (
            0.040880112777651245,
            0.02627265769813315,
            0.03260017413152539,
            0.03037111900115712,
            0.02386404446283515,
            0.01897572813234741,
            0.01923301504368416,
            0.02614185297297031,
            0.01281291791627108,
            0.015542177173904392,
        ),  # noqa: E501
        "M4": (
            0.049983622856357844,
            0.032755395903900385,
            0.0464494618843689,
            0.06233224590891654,
            0.027226834352011717,
            0.02688353890797752,
            0.018288920648559186,
            0.027138286487400933,
            0.016647263900480186,
            0.015153066220061151,
        ),  # noqa: E501
        "M5": (
            0.04206598764447244,
            0.035589139246599184,
            0.09991207351414957,
            0.04632571635000513,
            0.03702528830677027,
            0.02398442705841878,
            0.018728769938167387,
            0.020487412797804926,
            0.03412880060515614,
            0.01425830298231041,
        ),  # noqa: E501
        "M6": (
            0.03177125207281578,
            0.038210879166676474,
            0.022897777929546902,
            0.031786611176422425,
            0.021664205327344456,
            0.014502414931619873,
            0.018775529129346154,
            0.02393232492474861,
            0.015193935781772498,
            0.017646578127461003,
        ),  # noqa: E501
        "M7": (
            0.03840135248002624,
            0.03718683914731578,
            0.026967022534129442,
            0.023968655442161438,
            0.026031991060988944,
            0.023128298094237006,
            0.015929041669999186,
            0.02595143142479329,
            0.020006350750453,
            0.01436104192390331,
        ),  # noqa: E501
        "M8": (
            0.03524655946346928,
            0.022589615162941463,
            0.037256790344040905,
            0.028548915407926288,
            0.015094513551064151,
            0.01758108253017802,
            0.014691452663558889,
            0.021827438920964642,
            0.012412559851792787,
            0.010353648029998358,
        ),  # noqa: E501
        "M9": (
            0.04065716304804992,
            0.028279235440572967,
            0.03787076165651398,
            0.0497159731275612,
            0.02381682895885013,
            0.02049120604804244,
            0.016923128041790636,
            0.028248394849629,
            0.017381356260630407,
            0.01058547554394297,
        ),  # noqa: E501
        "M10": (
            0.027431983274420882,
            0.06260777145288554,
            0.034241716927835716,
            0.05593015110915622,
            0.02474730823989501,
            0.0187448744296349,
            0.019920828933960858,
            0.03675192807314101,
            0.014629262051232932,
            0.015968906266383056,
        ),  # noqa: E501
    },
}
"""The published optimal rewards per step: ``OPTIMAL[suite][map][task - 1]`` (Office
``M1`` is its one map; a single-task run uses its task's entry: Office t3, Craft t10).
Water has none: it is normalised by the best reward per step any agent reached."""


def tick_values(
    lengths: Sequence[float], rewards: Sequence[float], optimal: float | Sequence[float], setting: Setting
) -> list[float | None]:
    """One run's curve: the value of each tick (None where the run filled none).

    Args:
        lengths: Each training episode's env steps, in order.
        rewards: Each episode's reward (1 when the task was done, else 0).
        optimal: The optimal reward per step, or one per task for runs that cycle
            through tasks (episode ``i`` is task ``i mod len``).
        setting: Window, budget and ticks.

    """
    opt = [float(optimal)] if np.isscalar(optimal) else [float(x) for x in optimal]
    tick = setting.total_steps / setting.ticks
    out: list[float | None] = [None] * setting.ticks
    window: deque[float] = deque(maxlen=setting.window)
    steps = 0.0

    def record(index: int) -> None:
        if 0 <= index < setting.ticks and window and out[index] is None:
            out[index] = sum(window) / len(window)

    for i, (length, reward) in enumerate(zip(lengths, rewards, strict=True)):
        if length <= 0:  # only ε-moves, then cut: no env step to share the reward over
            continue
        value = (reward / length) / opt[i % len(opt)]
        end = steps + length
        if end % tick == 0:
            steps = end
            window.append(value)
            record(int((steps + length) // tick) - 1)
        else:
            if steps // tick != end // tick:
                record(int(end // tick) - 1)
            steps = end
            window.append(value)
        if (steps + length) // tick == setting.ticks:
            break
    return out


def percentiles(curves: Sequence[Sequence[float | None]], setting: Setting) -> list[tuple[float, float, float, float]]:
    """``(thousands of steps, p25, p50, p75)`` for every tick all ``curves`` filled."""
    tick = setting.total_steps / setting.ticks
    rows = []
    for i in range(setting.ticks):
        values = [c[i] for c in curves]
        if any(v is None for v in values):
            continue
        p25, p50, p75 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
        rows.append(((i + 1) * tick / 1000, float(p25), float(p50), float(p75)))
    return rows


def first_reaching(rows: Sequence[tuple[float, float, float, float]], level: float) -> float | None:
    """Steps (not thousands) at which the median first reaches ``level``, or None."""
    for k_steps, _, p50, _ in rows:
        if p50 >= level:
            return k_steps * 1000
    return None


def tail_mean(rows: Sequence[tuple[float, float, float, float]], end: float) -> float | None:
    """The mean of the median over the ticks in the last tenth of ``end`` env steps,
    ``(0.9 end, end]`` (None: no tick there).

    A run's value at one tick is the mean of its last few episodes (the published
    window), so a learner whose greedy policy fails in bursts swings by tenths from one
    tick to the next; the value at the end and the first tick at a level read one draw of
    that noise. This mean over the tail of a budget is the steadier summary; given our
    budget as ``end``, published curves are read over the same steps.
    """
    tail = [r[2] for r in rows if 0.9 * end < r[0] * 1000 <= end]
    return sum(tail) / len(tail) if tail else None


def steps_to_level(curve: Sequence[float | None], setting: Setting, level: float) -> int | None:
    """One run's env steps at which its curve first reaches ``level`` (None if never)."""
    tick = setting.total_steps / setting.ticks
    for i, v in enumerate(curve):
        if v is not None and v >= level:
            return int(round((i + 1) * tick))
    return None


def read_summary(text: str) -> list[tuple[float, float, float, float]]:
    """A published summary file (``results/summary/*.txt``): thousands of steps, p25, p50, p75."""
    rows = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 4:
            rows.append(tuple(float(x) for x in parts))
    return rows


def budget_steps(config) -> int:
    """A run's env step budget under ``train.autoreset``: ``episodes x steps_per_episode``
    (the deep learner's copies: times ``dqn.n_envs``).
    """
    steps = config.train.episodes * config.train.steps_per_episode
    return steps * config.dqn.n_envs if config.agent.kind == "dqn" else steps


def best_reward_per_step(runs: Sequence[Sequence[Sequence]]) -> float:
    """The best reward per step (1 / length of a completed episode) over every logged
    episode of every run (rows of ``episodes.csv``): the Water export's normaliser; 1
    when no episode completed the task (every value is then 0).
    """
    lengths = [r[4] for rows in runs for r in rows if r[6] == "done" and r[4] > 0]
    return 1.0 / min(lengths) if lengths else 1.0


def benchmark_metric(config, model, episode_rows) -> dict:
    """``benchmark.metric: rm`` for a finished run directory's episode log.

    Args:
        config: The run's configuration (task.name of the office or craft suite).
        model: The environment's exact model (for ``benchmark.optimal: exact``).
        episode_rows: The rows of ``episodes.csv`` (trainer order: run, block, index,
            steps, env steps, reward, outcome, running env steps).

    Returns:
        ``optimal`` (the value divided by), ``setting`` (window, budget, ticks),
        ``curves`` (one list of tick values per run), ``normalized_reward`` (each run's
        last filled tick), ``steps_to_normalized`` (``{"0.9": [...], "0.95": [...]}``,
        None where never), ``summary_rows`` (thousands of steps, p25, p50, p75) and
        ``median_steps_to_normalized`` (where the median over runs first reaches each level).

    """
    from deepqsq.tasks import RewardMachine, get_task

    spec = get_task(config.task.name)
    suite = spec.name.split("/")[0]
    published_map = "M1" if suite == "office" else f"M{config.env.kwargs.get('map', 0)}"
    by_run: list[list] = [[] for _ in range(config.train.runs)]
    for r in episode_rows:
        by_run[r[0]].append(r)
    for mine in by_run:
        mine.sort(key=lambda r: r[2])
    if config.benchmark.optimal == "published":
        if suite not in OPTIMAL or published_map not in OPTIMAL[suite]:
            raise ValueError(f"benchmark.optimal = published: no published constant for {suite} map {published_map}")
        optimal = OPTIMAL[suite][published_map][spec.number - 1]
    elif config.benchmark.optimal == "best":
        optimal = best_reward_per_step(by_run)
    else:
        from deepqsq.benchmarks.optimal import optimal_reward_per_step

        rm = RewardMachine.parse(spec.machine, dict(spec.rename))
        optimal = optimal_reward_per_step(model, rm, fall_off_pays=spec.fall_off_pays).value
    published = SETTINGS[f"{suite}-single"]
    setting = Setting(published.window, budget_steps(config), published.ticks)
    curves = []
    for mine in by_run:
        lengths = [r[4] for r in mine]
        rewards = [1.0 if r[6] == "done" else 0.0 for r in mine]
        curves.append(tick_values(lengths, rewards, optimal, setting))
    rows = percentiles(curves, setting)
    last = [next((v for v in reversed(c) if v is not None), None) for c in curves]
    return {
        "optimal": optimal,
        "setting": {"window": setting.window, "total_steps": setting.total_steps, "ticks": setting.ticks},
        "curves": curves,
        "normalized_reward": last,
        "steps_to_normalized": {str(lv): [steps_to_level(c, setting, lv) for c in curves] for lv in (0.9, 0.95)},
        "summary_rows": rows,
        "median_steps_to_normalized": {str(lv): first_reaching(rows, lv) for lv in (0.9, 0.95)},
    }


def iqm_interval(finals: Sequence[Sequence[float]], seed: int = 0, reps: int = 2000):
    """Interquartile mean of the runs' final values and its 95% stratified bootstrap
    interval (rliable; the strata are the groups of ``finals``, e.g. maps), or None when
    rliable is not installed (``pip install "deepqsq[bench]"``).

    Args:
        finals: One sequence of final values per stratum (shorter ones are repeated to
            the longest, as rliable needs a full runs x strata matrix).
        seed: The bootstrap's seed. rliable's stratified resampling draws from numpy's
            global generator (``np.random.choice``) whatever ``random_state`` it is given,
            so the global generator is seeded for the call and restored afterwards.
        reps: Bootstrap replications.

    Returns:
        ``(iqm, low, high)`` or None.

    """
    try:
        from rliable import library as rly
        from rliable import metrics
    except ImportError:
        return None
    width = max(len(f) for f in finals)
    scores = np.stack([np.resize(np.asarray(f, dtype=float), width) for f in finals], axis=1)
    import warnings

    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():  # arch's notice about its random_state argument
            warnings.simplefilter("ignore", FutureWarning)
            point, interval = rly.get_interval_estimates(
                {"ours": scores},
                lambda x: np.array([metrics.aggregate_iqm(x)]),
                reps=reps,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)
    return float(point["ours"][0]), float(interval["ours"][0, 0]), float(interval["ours"][1, 0])
