"""``dqn.elite_episodes``: the store keeps exactly the transitions, bounds included, of the
best ended episodes by their return from the first move (recomputed here from an
independent log of the run's product steps), under its admission rule; minibatches
draw ``dqn.elite_fraction`` from it; without it a run samples as before; resume is
exact; the option is refused without return bounds."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import torch
from test_nstep import CASES, _check_log, _options, _reference_run
from test_return_bound import _forward_return, resume_beside

from deepqsq.config import load_config
from deepqsq.deep.elite import EliteReplay
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def _rows(*actions: int) -> dict[str, torch.Tensor]:
    return {"action": torch.tensor(actions), "bound": torch.zeros(len(actions))}


def test_admission_keeps_the_best_and_drops_the_oldest_of_equal_lowest():
    store = EliteReplay(2)
    assert not store.admit((0, 0), 0.0) and not store.admit((0, 1), float("-inf"))  # nothing earned
    assert store.admit((0, 2), 0.5) and store.admit((1, 0), 0.5)
    assert not store.admit((1, 1), 0.5)  # not strictly better than the lowest
    assert store.admit((1, 2), 0.7)
    assert set(store.score) == {(1, 0), (1, 2)}  # (0, 2) and (1, 0) tied lowest: the older went
    assert not store.wants((0, 2)) and store.wants((1, 0))
    store.add((1, 0), _rows(1, 2))
    store.add((0, 2), _rows(9))  # an episode no longer kept: ignored
    store.add((1, 2), _rows(3))
    assert store.size == 3
    drawn = store.sample(200, np.random.default_rng(0))["action"]
    assert set(drawn.tolist()) == {1, 2, 3}
    assert store.admit((2, 0), 0.9)  # drops (1, 0) and its transitions
    assert store.size == 1 and store.sample(5, np.random.default_rng(0))["action"].tolist() == [3] * 5


def _episodes(ref):
    """The ended episodes in the order they ended (within a step, by copy): copy, the
    steps of its moves, and the automaton state of its first move."""
    n_copies = ref.product.n
    moves: list[list[int]] = [[] for _ in range(n_copies)]
    first_e = [0] * n_copies
    ended = []
    for t, s in enumerate(ref.log):
        for c in range(n_copies):
            if s["move"][c]:
                if not moves[c]:
                    first_e[c] = int(s["e"][c])
                moves[c].append(t)
        for c in np.flatnonzero(s["stop"]):
            if moves[c]:
                ended.append((int(c), moves[c], first_e[c]))
            moves[c] = []
    return ended


def _kept(ref, k: int) -> list:
    """The episodes the store must hold: admission rule applied to the forward scores."""
    kept: dict[int, tuple[float, tuple]] = {}  # insertion order
    for i, (c, steps, e0) in enumerate(_episodes(ref)):
        score = _forward_return(ref, steps[0], c, e0)
        if not score > 0:
            continue
        if len(kept) >= k:
            worst = min(kept, key=lambda j: kept[j][0])
            if not score > kept[worst][0]:
                continue
            del kept[worst]
        kept[i] = (score, (c, steps))
    return [v[1] for v in kept.values()]


@pytest.mark.parametrize(
    "case, n, counterfactual",
    [
        pytest.param("eps", 1, False, id="eps-n1"),
        pytest.param("eps", 1, True, id="eps-n1-counterfactual"),
        pytest.param("sink-continue", 3, True, id="sink-continue-n3-counterfactual"),
    ],
)
def test_the_store_holds_the_best_episodes_moves_with_their_bounds(case, n, counterfactual):
    k = 3
    ref = _reference_run(CASES[case], n, counterfactual, True, 310, "dqn.return_bound=true", f"dqn.elite_episodes={k}")
    _check_log(ref)
    product = ref.product
    task, auto = product.task, product.auto
    live = [e for e in range(auto.n_states) if not auto.sink[e] and not task.terminal[e]]
    horizon = len(ref.log)
    want = Counter()
    kept = _kept(ref, k)
    assert len(kept) == k  # enough completed episodes to fill and replace
    for c, steps in kept:
        for t in steps:
            if t + n - 1 >= horizon:
                continue  # still in the n-step queue
            s = ref.log[t]
            e_real = int(s["e"][c])
            for e0 in [e_real] + ([e for e in live if e != e_real] if counterfactual else []):
                obs = np.concatenate([s["features"][c], product.automaton_features[e0]]).astype(np.float32)
                want[(obs.tobytes(), int(s["action"][c]), float(np.float32(_forward_return(ref, t, c, e0))))] += 1
    elite = ref.run.bound.elite
    data = elite._all()
    got = Counter(
        (data["obs"][i].numpy().tobytes(), int(data["action"][i]), float(data["bound"][i]))
        for i in range(len(data["action"]))
    )
    assert got == want
    assert len(elite.score) == k


def test_minibatches_mix_in_the_elite_share_and_are_unchanged_without_it():
    base = [*CASES["eps"], "dqn.return_bound=true", "train.max_episode_steps=20", "dqn.batch_size=8"]
    run = prepare(load_config(None, _options(*base, "dqn.elite_episodes=2", "dqn.elite_fraction=0.25"))).runner
    run.begin_episode(1)
    run.advance(300)
    r = run.state[0]
    assert r.bound.elite.size > 0
    marked = r.bound.elite._all()
    marked["reward"].fill_(123.0)  # tell the elite rows apart
    batch = r.sample(8, torch.device("cpu"))
    assert batch.obs.shape[0] == 8
    assert (batch.reward == 123.0).tolist() == [False] * 6 + [True] * 2
    # without the option a run draws exactly what the ring buffer's sample draws
    plain = prepare(load_config(None, _options(*base))).runner
    plain.begin_episode(1)
    plain.advance(50)
    p = plain.state[0]
    state = p.rng.bit_generator.state
    a = p.sample(8, torch.device("cpu"))
    p.rng.bit_generator.state = state
    b = p.buffer.sample(8, p.rng, torch.device("cpu"))
    assert torch.equal(a.obs, b.obs) and torch.equal(a.action, b.action)


def elite_config(*extra: str):
    """A small run with 3-step counterfactual transitions, return bounds and three elite
    episodes (``extra``: more settings, last wins)."""
    return load_config(
        None,
        _options(
            *CASES["eps"],
            "dqn.n_step=3",
            "agent.counterfactual=true",
            "dqn.return_bound=true",
            "dqn.elite_episodes=3",
            "dqn.learning_starts=50",
            "train.max_episode_steps=20",
            *extra,
        ),
    )


def test_elite_episodes_resume_exactly_from_a_pickled_checkpoint():
    config = elite_config()
    a = prepare(config).runner
    a.begin_episode(1)
    a.advance(200)
    assert a.state[0].bound.elite.size > 0
    b = resume_beside(config, a, 100)
    ea, eb = a.state[0].bound.elite, b.state[0].bound.elite
    assert ea.score == eb.score
    for name, t in ea._all().items():
        assert torch.equal(t, eb._all()[name])


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["dqn.elite_episodes=4"], "set dqn.return_bound=true"),
        (["dqn.elite_episodes=-1"], "must be 0 or more"),
        (["dqn.elite_fraction=1.0"], "must lie in (0, 1)"),
        (["dqn.elite_fraction=0.5"], "is read only with dqn.elite_episodes"),
    ],
)
def test_bad_elite_settings_are_refused_with_one_line(overrides, needle):
    with pytest.raises(ConfigError) as err:
        load_config(None, _options("train.max_episode_steps=20", *overrides))
    assert needle in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith("dqn.elite")
