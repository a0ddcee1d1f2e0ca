"""``dqn.n_step``: the n-step transitions equal the one-step transitions of the same
steps chained by hand (returns, discounts, states reached, terminal flags; real and
counterfactual chains), and every transition stored equals, field by field and in
number per vector step, an independent reference recomputed from a log of the run's
product steps and the task's tables (ε-moves, waiting copies, episode ends, terminal
states, chains through rejecting sinks that do not end the episode); episode ends cut
the chains, resume from a pickled checkpoint is exact, bad settings are refused with
one line."""

from __future__ import annotations

import pickle
from collections import Counter, deque
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from deepqsq.config import load_config
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare

BASE = [
    "task.formula=(!c U a) & (!c U b)",  # the paper's grid; three live automaton states
    "task.on_accept=terminate",
    "task.on_violation=terminate",
    "task.r_F=0.5",
    "task.gamma_F=0.9",
    "agent.kind=dqn",
    "explore.schedule=constant",
    "explore.start=1.0",
    "safety.enabled=false",
    "train.runs=1",
    "train.plots=false",
    "train.autoreset=true",
    "train.max_episode_steps=100",
    "dqn.n_envs=4",
    "dqn.hidden=[16]",
    "dqn.learning_starts=1000000000",  # no updates: both runs take the same steps
    "dqn.buffer_size=100000",
]
STEPS = 500


def _buffer(n_step: int, counterfactual: bool):
    """The transitions of ``STEPS`` vector steps, in the order stored."""
    config = load_config(None, [*BASE, f"dqn.n_step={n_step}", f"agent.counterfactual={str(counterfactual).lower()}"])
    runner = prepare(config).runner
    runner.begin_episode(1)
    run = runner.state[0]
    ends, restart = set(), run.restart_rows

    def logged_restart(rows):  # the copies whose episode ended at this vector step
        ends.update((run.vector_steps - 1, int(c)) for c in rows)
        restart(rows)

    run.restart_rows = logged_restart
    runner.advance(STEPS)
    n = run.buffer.size
    data = {k: v[:n].numpy() for k, v in run.buffer.data.items()}
    runner.ends = ends
    return data, run.product, runner


def _automaton_state(product, obs: np.ndarray) -> np.ndarray:
    """The E-LDGBA state of each network input, by its automaton features."""
    rows = product.automaton_features
    match = (obs[:, None, product.env.feature_dim :] == rows[None]).all(axis=2)
    assert (match.sum(axis=1) == 1).all()
    return match.argmax(axis=1)


def _one_step_table(counterfactual: bool):
    """(step, copy, e) -> the one-step transition, from the n = 1 buffer's order; and
    (step, copy) -> the copy's own automaton state there (the start of its real chain)."""
    data, product, runner = _buffer(1, counterfactual)
    e = _automaton_state(product, data["obs"])
    copies = product.n
    live = runner.live_e
    table, starts, i = {}, {}, 0
    for t in range(STEPS):
        real = {}
        for c in range(copies):  # the real transitions: every copy, in row order
            table[t, c, int(e[i])] = i
            real[c] = starts[t, c] = int(e[i])
            i += 1
        if counterfactual:  # then each copy's relabelled ones (no ε-moves here)
            for c in range(copies):
                for ec in live:
                    if ec != real[c]:
                        table[t, c, int(ec)] = i
                        assert e[i] == ec
                        i += 1
    assert i == len(e)
    return data, table, starts, product, runner.ends


@pytest.mark.parametrize("counterfactual", [False, True])
def test_n_step_transitions_equal_the_chained_one_step_ones(counterfactual):
    n = 3
    one, table, real, product, ends = _one_step_table(counterfactual)
    many, _, runner = _buffer(n, counterfactual)
    copies, live = product.n, runner.live_e
    e_one = _automaton_state(product, one["next_obs"])
    # the chains emitted at step t + n - 1 start at step t: per copy the real one (from
    # the state the n = 1 run was in: both runs take the same steps), then
    # (counterfactual) the copy's other live states
    i, checked, cut, full = 0, 0, 0, 0
    for t in range(STEPS - n + 1):
        starts = [(c, real[t, c]) for c in range(copies)]
        if counterfactual:
            starts += [(c, int(ec)) for c in range(copies) for ec in live if ec != starts[c][1]]
        for c, e0 in starts:
            ret, disc, e, k = 0.0, 1.0, e0, 0
            while True:
                j = table[t + k, c, e]
                ret += disc * one["reward"][j]
                disc *= one["discount"][j]
                e = int(e_one[j])
                k += 1
                if one["terminal"][j] or k == n:
                    full += k == n
                    break
                if (t + k - 1, c) in ends:  # the copy's episode ended (reset, or the 100-step limit)
                    cut += 1
                    break
                assert np.array_equal(one["obs"][table[t + k, c, e]], one["next_obs"][j])
            assert many["obs"][i] == pytest.approx(one["obs"][table[t, c, e0]])
            assert many["action"][i] == one["action"][table[t, c, e0]]
            assert many["reward"][i] == pytest.approx(ret, abs=1e-6)
            assert many["discount"][i] == pytest.approx(disc, rel=1e-6)
            assert many["next_obs"][i] == pytest.approx(one["next_obs"][j])
            assert many["terminal"][i] == one["terminal"][j]
            assert (many["next_mask"][i] == one["next_mask"][j]).all()
            i += 1
            checked += 1
    assert i == len(many["action"])  # exactly these transitions were stored, no more
    assert checked >= (STEPS - n) * copies
    assert cut > 0  # some chains were cut by an episode end (reset, or the 100-step limit)
    assert full > 0  # full n-step segments occur
    assert np.any(many["terminal"])  # plants end episodes
    assert not counterfactual or np.any(many["reward"] > 0)  # relabelled chains near the goal are paid


def test_without_autoreset_the_queue_is_flushed_at_each_block():
    opts = [o for o in BASE if not o.startswith("train.")] + ["train.runs=1", "train.plots=false", "train.episodes=2"]
    config = load_config(None, [*opts, "dqn.n_step=5", "train.steps_per_episode=30"])
    runner = prepare(config).runner
    runner.begin_episode(1)
    runner.advance(30)
    run = runner.state[0]
    moves = sum(int(s["moved"].sum()) for s in run.nstep.steps)
    before = run.buffer.size
    runner.begin_episode(2)  # every copy restarts: the queued moves are stored
    assert not run.nstep.steps
    assert run.buffer.size == before + moves


@pytest.mark.parametrize(
    "override, needle",
    [
        ("dqn.n_step=0", "dqn.n_step = 0 must lie in [1, 100]"),
        ("safety.enabled=true", "learned safety values"),
        ("task.shaping=true", "shaping"),
        ("bonus.kind=rnd", "novelty bonus"),
    ],
)
def test_bad_n_step_settings_are_refused(override, needle):
    n = [] if override.startswith("dqn.n_step") else ["dqn.n_step=3"]
    with pytest.raises(ConfigError) as err:
        load_config(None, [*BASE, *n, override])
    assert "dqn.n_step" in str(err.value) and needle in str(err.value)
    assert "\n" not in str(err.value)


# ------------------------------------------------ an independent reference from a step log

EPS = ["task.formula=FG a & G !c", "task.on_accept=continue"]  # an ε-move out of the initial state
CASES = {
    # ε-moves; the rejecting sinks end the episode
    "eps": [*EPS, "task.on_violation=terminate"],
    # ε-moves; no terminal state: chains start in and run through the sinks
    "eps-continue": [*EPS, "task.on_violation=continue"],
    # BASE's formula: a rejecting sink that does not end the episode, a terminal done state
    "sink-continue": ["task.on_violation=continue"],
}


def _options(*overrides: str) -> list[str]:
    """BASE with ``overrides`` in place of the settings they name."""
    keys = {o.split("=", 1)[0] for o in overrides}
    return [o for o in BASE if o.split("=", 1)[0] not in keys] + list(overrides)


def _reference_run(case: list[str], n: int, counterfactual: bool, autoreset: bool, steps: int = 300, *extra: str):
    """:func:`_logged_run` of a reference case (its overrides ``case``) with ``n``-step
    transitions: with autoreset one training episode of ``steps`` vector steps, episodes
    cut at 20 steps; without, three training episodes of 40 steps, nothing cut."""
    overrides = [*case, f"dqn.n_step={n}", f"agent.counterfactual={str(counterfactual).lower()}", *extra]
    if autoreset:
        return _logged_run([*overrides, "train.max_episode_steps=20"], (steps,))
    no_reset = ["train.autoreset=false", "train.max_episode_steps=0", "train.episodes=3"]
    return _logged_run([*overrides, *no_reset], (40, 40, 40))


def _logged_run(overrides, blocks):
    """Run one training episode of ``blocks[i]`` vector steps each (then one more
    episode start) and log every product step of the run from outside the learner:
    per copy the automaton state, features and available actions before, the action
    and whether the copy was active, the letter, features, available actions and
    automaton state after, the terminated and truncated flags, and whether the copy was
    restarted after the step (autoreset, or all copies at an episode start); plus the
    buffer's size before each step.
    """
    config = load_config(None, _options(*overrides))
    runner = prepare(config).runner
    run = runner.state[0]
    product, env = run.product, run.env
    log = []
    step, restart = product.step, run.restart_rows

    def logged_step(actions, active, rng):
        before = {
            "size": run.buffer.size,
            "e": product.e.copy(),
            "features": env.features().copy(),
            "available": env.available().copy(),
            "action": np.array(actions, dtype=np.int64),
            "active": np.array(active, dtype=bool),
        }
        out = step(actions, active, rng)
        log.append(
            {
                **before,
                "letter": env.letters().copy(),
                "next_features": env.features().copy(),
                "next_available": env.available().copy(),
                "next_e": product.e.copy(),
                "terminated": out.terminated.copy(),
                "truncated": out.truncated.copy(),
                "moved": (out.valid & ~out.epsilon).copy(),
                "restarted": np.zeros(product.n, dtype=bool),
            }
        )
        return out

    def logged_restart(rows):
        if log:
            log[-1]["restarted"][rows] = True
        restart(rows)

    product.step, run.restart_rows = logged_step, logged_restart
    for episode, steps in enumerate(blocks, 1):
        runner.begin_episode(episode)
        runner.advance(steps)
    runner.begin_episode(len(blocks) + 1)  # without train.autoreset every copy restarts
    size = run.buffer.size
    data = {k: v[:size].numpy() for k, v in run.buffer.data.items()}
    flushes = [] if config.train.autoreset else list(np.cumsum(blocks) - 1)
    return SimpleNamespace(
        config=config,
        run=run,
        product=product,
        log=log,
        sizes=[s["size"] for s in log] + [size],
        data=data,
        flushes=flushes,
    )


def _record(product, e, features, action, reward, discount, e1, next_features, next_available, terminal, env_move):
    """One transition as the buffer holds it (network inputs built from the automaton's features)."""
    auto_features = product.automaton_features
    obs = np.concatenate([features, auto_features[e]]).astype(np.float32)
    next_obs = np.concatenate([next_features, auto_features[e1]]).astype(np.float32)
    mask = np.concatenate([next_available, product.auto.eps_available[e1]]).astype(bool)
    key = (obs.tobytes(), int(action), next_obs.tobytes(), mask.tobytes(), bool(terminal), bool(env_move))
    return (*key, float(reward), float(discount))


def _stored(data, lo: int, hi: int) -> list:
    return [
        (
            data["obs"][i].tobytes(),
            int(data["action"][i]),
            data["next_obs"][i].tobytes(),
            data["next_mask"][i].tobytes(),
            bool(data["terminal"][i]),
            bool(data["env_move"][i]),
            float(data["reward"][i]),
            float(data["discount"][i]),
        )
        for i in range(lo, hi)
    ]


def _check_log(ref) -> None:
    """The log is self-consistent and each copy's moves, ε-moves, terminal steps and
    restarts are what the task tables and the settings say; adds, per step, ``move``,
    ``eps`` and ``stop`` (the copy's episode ended with the step)."""
    product, cfg = ref.product, ref.config
    task, auto = product.task, product.auto
    n_env = product.n_env_actions
    rows = np.arange(product.n)
    length = np.zeros(product.n, dtype=np.int64)
    for t, s in enumerate(ref.log):
        act, a, e = s["active"], s["action"], s["e"]
        s["move"] = act & (a < n_env) & s["available"][rows, np.minimum(a, n_env - 1)]
        s["eps"] = act & (a >= n_env)
        e1 = np.where(s["move"], auto.next[e, s["letter"]], e)
        if auto.n_eps:
            jump = auto.eps_next[e, np.clip(a - n_env, 0, auto.n_eps - 1)]
            assert (jump[s["eps"]] >= 0).all()  # only offered ε-moves are taken
            e1 = np.where(s["eps"], jump, e1)
        assert (s["move"] == s["moved"]).all() and (e1 == s["next_e"]).all()
        terminated = s["move"] & task.terminal[e1]
        assert (terminated == s["terminated"]).all()
        assert np.array_equal(s["features"][~s["move"]], s["next_features"][~s["move"]])  # only moves move
        length += act
        if cfg.train.autoreset:
            limit = cfg.train.max_episode_steps
            ends = act & (terminated | s["truncated"] | ((limit > 0) & (length >= limit)))
            assert (s["restarted"] == ends).all()
        else:
            assert (s["restarted"] == (t in ref.flushes)).all()
        s["stop"] = (act & (terminated | s["truncated"])) | s["restarted"]
        length[s["restarted"]] = 0
        if t + 1 < len(ref.log):  # the next step starts where this one left off
            keep = ~s["restarted"]
            nxt = ref.log[t + 1]
            assert (nxt["e"][keep] == s["next_e"][keep]).all()
            assert np.array_equal(nxt["features"][keep], s["next_features"][keep])
            assert (nxt["active"][keep] == (act & ~s["stop"])[keep]).all()


def _expected(ref):
    """Per vector step, the transitions it stores, from the log and the task's tables
    only; and what the segments met (counts)."""
    _check_log(ref)
    product, log, cfg = ref.product, ref.log, ref.config
    task, auto = product.task, product.auto
    n, counterfactual = cfg.dqn.n_step, cfg.agent.counterfactual
    n_env, horizon = product.n_env_actions, len(log)
    live = [e for e in range(auto.n_states) if not auto.sink[e] and not task.terminal[e]]
    blocks = [[] for _ in range(horizon)]
    seen = Counter()
    for t, s in enumerate(log):
        for c in np.flatnonzero(s["active"] & ~s["move"]):  # ε-moves (and no-ops): one step
            seen["one-step"] += 1
            seen["eps one-step"] += bool(s["eps"][c])
            blocks[t].append(
                _record(
                    product,
                    *(s["e"][c], s["features"][c], s["action"][c], 0.0, task.gamma_F, s["next_e"][c]),
                    *(s["next_features"][c], s["next_available"][c], False, False),
                )
            )
        if counterfactual and auto.n_eps:  # the ε-moves every live state offers where the copy is now
            for c in np.flatnonzero(s["active"]):
                for ec in live:
                    for k in np.flatnonzero(auto.eps_next[ec] >= 0):
                        seen["eps relabel"] += 1
                        blocks[t].append(
                            _record(
                                product,
                                *(ec, s["next_features"][c], n_env + k, 0.0, task.gamma_F, auto.eps_next[ec, k]),
                                *(s["next_features"][c], s["next_available"][c], False, False),
                            )
                        )
        flush = min([f for f in ref.flushes if f >= t], default=horizon)
        emitted = min(t + n - 1, flush)  # stored once the n - 1 steps after it are known
        if emitted >= horizon:
            continue  # still queued
        for c in np.flatnonzero(s["move"]):
            e_real = int(s["e"][c])
            for e0 in [e_real] + ([e for e in live if e != e_real] if counterfactual else []):
                ret, disc, e, path = 0.0, 1.0, e0, [e0]
                for k in range(n):
                    u = log[t + k]
                    if k and not u["move"][c]:
                        seen["cut before an ε-move" if u["eps"][c] else "cut before a wait"] += 1
                        break
                    letter = u["letter"][c]
                    ret += disc * task.reward_table[e, letter]
                    disc *= task.discount_table[e, letter]
                    e = int(auto.next[e, letter])
                    path.append(e)
                    last = u
                    if task.terminal[e]:
                        seen["terminal"] += 1
                        break
                    if u["stop"][c]:
                        seen["cut by an episode end"] += 1
                        break
                seen["chains"] += 1
                seen["full"] += len(path) == n + 1
                seen["counterfactual"] += e0 != e_real
                seen["starts in a sink"] += bool(auto.sink[e0])
                seen["runs through a sink"] += bool(auto.sink[path[1:-1]].any())
                blocks[emitted].append(
                    _record(
                        product,
                        *(e0, s["features"][c], s["action"][c], ret, disc, e),
                        *(
                            last["next_features"][c],
                            last["next_available"][c],
                            task.terminal[e],
                            n == 1 and e0 == e_real,
                        ),
                    )
                )
    return blocks, seen


def _compare(ref, blocks) -> None:
    """The buffer holds, after each vector step, exactly the transitions of ``blocks``."""
    assert ref.sizes[0] == 0 and ref.sizes[-1] == sum(map(len, blocks))
    for t, want in enumerate(blocks):
        got = _stored(ref.data, ref.sizes[t], ref.sizes[t + 1])
        assert len(got) == len(want), f"step {t}: {len(got)} transitions stored, {len(want)} expected"
        for g, w in zip(sorted(got), sorted(want), strict=True):  # the same transitions, in any order
            assert g[:6] == w[:6], f"step {t}: a transition differs (inputs, action, mask or flags)"
            assert g[6] == pytest.approx(w[6], abs=1e-6), f"step {t}: reward"
            assert g[7] == pytest.approx(w[7], rel=1e-6), f"step {t}: discount"


REFERENCE = [
    # n = 1: the reference against the one-step path (moves, relabels, ε-moves)
    pytest.param("eps", 1, True, True, id="eps-n1-counterfactual"),
    pytest.param("eps", 3, False, True, id="eps-n3"),
    pytest.param("eps", 3, True, True, id="eps-n3-counterfactual"),
    pytest.param("eps-continue", 4, True, True, id="eps-continue-n4-counterfactual"),
    pytest.param("sink-continue", 3, False, True, id="sink-continue-n3"),
    pytest.param("sink-continue", 3, True, True, id="sink-continue-n3-counterfactual"),
    # waiting copies and the queue stored at each episode start
    pytest.param("eps", 3, True, False, id="eps-n3-counterfactual-no-autoreset"),
]


@pytest.mark.parametrize("case, n, counterfactual, autoreset", REFERENCE)
def test_n_step_transitions_equal_a_reference_from_the_step_log(case, n, counterfactual, autoreset):
    ref = _reference_run(CASES[case], n, counterfactual, autoreset)
    blocks, seen = _expected(ref)
    _compare(ref, blocks)
    task, auto = ref.product.task, ref.product.auto
    # the cases the segments meet occur
    assert seen["chains"] > 0
    assert not counterfactual or seen["counterfactual"] > 0
    if n > 1:
        assert seen["full"] > 0 and seen["cut by an episode end"] > 0
    if auto.n_eps:
        assert seen["eps one-step"] > 0
        assert n == 1 or seen["cut before an ε-move"] > 0
        assert not counterfactual or seen["eps relabel"] > 0
    if task.terminal.any():
        assert seen["terminal"] > 0
    if case.endswith("continue"):
        assert seen["starts in a sink"] > 0
        assert n == 1 or not counterfactual or seen["runs through a sink"] > 0
    if not autoreset:
        assert any((~s["active"]).any() for s in ref.log)  # some copies waited


def _same(a, b) -> bool:
    """Deep equality of checkpoint pieces (dicts, sequences, arrays, tensors, scalars)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple | deque):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and torch.equal(a, b)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def test_n_step_resumes_exactly_from_a_pickled_checkpoint():
    config = load_config(
        None,
        _options(
            *CASES["eps-continue"],
            "dqn.n_step=4",
            "agent.counterfactual=true",
            "dqn.learning_starts=50",
            "train.max_episode_steps=20",
        ),
    )
    a = prepare(config).runner
    a.begin_episode(1)
    a.advance(123)
    queued = a.state[0].nstep.steps
    assert len(queued) == 3 and any(s["moved"].any() for s in queued)  # a full queue is saved
    state = a.state_dict()
    blob = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)  # as the trainer writes it
    a.advance(80)
    # the saved state shares no array with the live run: continuing left it as written
    # (all but the network's own parameters and optimiser, which torch hands out as is)
    saved = pickle.loads(blob)
    for key in saved["runs"][0]:
        if key != "dqn":
            assert _same(state["runs"][0][key], saved["runs"][0][key]), key
    b = prepare(config).runner
    loaded = pickle.loads(blob)
    b.load_state_dict(loaded)
    b.advance(80)
    # nor does the resumed run share arrays with the checkpoint it was loaded from
    assert _same(loaded["runs"][0]["nstep"], pickle.loads(blob)["runs"][0]["nstep"])
    ra, rb = a.state[0], b.state[0]
    assert ra.buffer.size == rb.buffer.size > state["runs"][0]["buffer"]["size"]
    for k, v in ra.buffer.data.items():
        assert np.array_equal(v[: ra.buffer.size].numpy(), rb.buffer.data[k][: rb.buffer.size].numpy()), k
    assert _same(ra.nstep.state_dict(), rb.nstep.state_dict())
    assert ra.rng.bit_generator.state == rb.rng.bit_generator.state
    assert (ra.product.e == rb.product.e).all() and (ra.env.state == rb.env.state).all()
