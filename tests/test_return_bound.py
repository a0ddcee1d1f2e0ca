"""``dqn.return_bound``: every stored environment move (real or relabelled, one-step or
n-step) carries, once its episode has ended, the discounted return of the copy's later
moves read from the transition's own automaton state, recomputed here forward from an
independent log of the run's product steps and the task's tables; moves of episodes
still running and ε-moves carry none; the target is the bound where the bound is higher;
resume from a checkpoint is exact; settings where the return is no bound are refused."""

from __future__ import annotations

import pickle
from collections import defaultdict

import numpy as np
import pytest
import torch
from test_nstep import CASES, _check_log, _options, _reference_run

from deepqsq.config import load_config
from deepqsq.deep.dqn import DQN
from deepqsq.deep.replay import Batch
from deepqsq.errors import ConfigError
from deepqsq.training.run import prepare


def _forward_return(ref, t: int, c: int, e0: int) -> float:
    """The return of copy ``c``'s moves from step ``t`` on, read from automaton state
    ``e0``, up to the chain's terminal state or the end of the copy's episode (``-inf``
    if the log ends before the episode: the bounds are written when it ends)."""
    task, auto = ref.product.task, ref.product.auto
    if not any(u["stop"][c] for u in ref.log[t:]):
        return float("-inf")
    ret, disc, e = 0.0, 1.0, e0
    for u in ref.log[t:]:
        if u["move"][c]:
            letter = u["letter"][c]
            ret += disc * task.reward_table[e, letter]
            disc *= task.discount_table[e, letter]
            e = int(auto.next[e, letter])
            if task.terminal[e]:
                return ret
        if u["stop"][c]:
            return ret
    return float("-inf")


def _expected(ref) -> dict:
    """(network input, action) -> the bounds of the stored moves that start there."""
    _check_log(ref)
    product, cfg = ref.product, ref.config
    task, auto = product.task, product.auto
    n, horizon = cfg.dqn.n_step, len(ref.log)
    live = [e for e in range(auto.n_states) if not auto.sink[e] and not task.terminal[e]]
    want = defaultdict(list)
    for t, s in enumerate(ref.log):
        flush = min([f for f in ref.flushes if f >= t], default=horizon)
        if min(t + n - 1, flush) >= horizon:
            continue  # still in the n-step queue
        for c in np.flatnonzero(s["move"]):
            e_real = int(s["e"][c])
            for e0 in [e_real] + ([e for e in live if e != e_real] if cfg.agent.counterfactual else []):
                obs = np.concatenate([s["features"][c], product.automaton_features[e0]]).astype(np.float32)
                want[(obs.tobytes(), int(s["action"][c]))].append(_forward_return(ref, t, c, e0))
    return want


LOCAL = {
    # a recurrence task: the accepting frontier resets, so the states before and after a
    # move read the same letters differently
    "recur": ["task.formula=GF a & GF b", "task.on_accept=continue", "task.on_violation=continue"],
}


def _case(name: str) -> list[str]:
    return LOCAL[name] if name in LOCAL else CASES[name]


CASES_BOUND = [
    pytest.param("eps", 1, False, True, id="eps-n1"),
    pytest.param("recur", 1, True, True, id="recur-n1-counterfactual"),
    pytest.param("recur", 3, False, True, id="recur-n3"),
    pytest.param("eps", 1, True, True, id="eps-n1-counterfactual"),
    pytest.param("eps-continue", 4, True, True, id="eps-continue-n4-counterfactual"),
    pytest.param("sink-continue", 3, True, True, id="sink-continue-n3-counterfactual"),
    pytest.param("eps", 3, True, False, id="eps-n3-counterfactual-no-autoreset"),
]


@pytest.mark.parametrize("case, n, counterfactual, autoreset", CASES_BOUND)
def test_bounds_equal_the_returns_recomputed_from_the_step_log(case, n, counterfactual, autoreset):
    # with autoreset 310 steps: 10 steps into an episode of every copy
    ref = _reference_run(_case(case), n, counterfactual, autoreset, 310, "dqn.return_bound=true")
    want = _expected(ref)
    data, n_env = ref.data, ref.product.n_env_actions
    got = defaultdict(list)
    unbounded_eps = 0
    for i in range(len(data["action"])):
        b = float(data["bound"][i])
        key = (data["obs"][i].tobytes(), int(data["action"][i]))
        if np.isfinite(b) or key in want:
            got[key].append(b)
        unbounded_eps += int(data["action"][i]) >= n_env and not np.isfinite(b)
    assert (data["bound"][data["action"] >= n_env] == -np.inf).all()  # ε-moves: no bound
    assert got.keys() == want.keys()
    finite = pending = 0
    for key, w in want.items():
        g = got[key]
        # a non-move (an unavailable action) from the same input adds a -inf entry
        extra = len(g) - len(w)
        assert extra >= 0
        w = sorted(w + [float("-inf")] * extra)
        np.testing.assert_allclose(sorted(g), w, rtol=1e-5, atol=1e-7)
        finite += sum(np.isfinite(w))
        pending += sum(not np.isfinite(x) for x in w)
    assert finite > 0 and any(b > 0 for v in want.values() for b in v)  # completed tasks paid
    if autoreset:
        assert pending > 0  # the episodes running at the end have no bound yet
    if ref.product.auto.n_eps:
        assert unbounded_eps > 0


def test_the_target_is_raised_to_the_bound_and_only_there():
    torch.manual_seed(0)
    dqn = DQN(3, 2, (16,), 1e-2, 1.0, 10.0, "hard", 10, 0.005, torch.device("cpu"), 0)
    obs = torch.eye(3)[[0, 1, 2, 2]]
    batch = Batch(
        obs=obs,
        action=torch.tensor([0, 0, 1, 0]),
        reward=torch.tensor([0.2, 0.2, 0.0, 0.0]),
        discount=torch.full((4,), 0.9),
        next_obs=obs,
        next_mask=torch.ones(4, 2, dtype=torch.bool),
        terminal=torch.ones(4, dtype=torch.bool),
        env_move=torch.ones(4, dtype=torch.bool),
        displacement=torch.zeros(4, 2),
        disp_class=torch.zeros(4, dtype=torch.int64),
        safe_next=torch.ones(4),
        bound=torch.tensor([0.7, 0.1, float("-inf"), 0.5]),
    )
    for _ in range(600):
        dqn.update(batch)
    q = dqn.values(obs)[torch.arange(4), batch.action]
    np.testing.assert_allclose(q.numpy(), [0.7, 0.2, 0.0, 0.5], atol=0.02)


def resume_beside(config, a, steps: int):
    """Pickle runner ``a``'s checkpoint, advance ``a`` by ``steps``, and advance a new
    runner restored from the checkpoint by as many; assert both Q-networks are equal;
    return the new runner."""
    blob = pickle.dumps(a.state_dict(), protocol=pickle.HIGHEST_PROTOCOL)
    a.advance(steps)
    b = prepare(config).runner
    b.load_state_dict(pickle.loads(blob))
    b.advance(steps)
    for pa, pb in zip(a.state[0].dqn.q.parameters(), b.state[0].dqn.q.parameters(), strict=True):
        assert torch.equal(pa, pb)
    return b


def test_return_bound_resumes_exactly_from_a_pickled_checkpoint():
    config = load_config(
        None,
        _options(
            *CASES["eps-continue"],  # no terminal state: every copy's episode is cut at 20 steps
            "dqn.n_step=3",
            "agent.counterfactual=true",
            "dqn.return_bound=true",
            "dqn.learning_starts=50",
            "train.max_episode_steps=20",
        ),
    )
    a = prepare(config).runner
    a.begin_episode(1)
    a.advance(130)
    assert a.state[0].bound.pending  # moves wait for their episode's end
    a.advance(10)  # the episodes end at step 140, their last two steps still queued
    assert a.state[0].bound.last and any(s["moved"].any() for s in a.state[0].nstep.steps)
    b = resume_beside(config, a, 80)
    ra, rb = a.state[0], b.state[0]
    assert ra.buffer.added == rb.buffer.added
    assert torch.equal(ra.buffer.data["bound"], rb.buffer.data["bound"])
    assert torch.isfinite(ra.buffer.data["bound"]).sum() > 0


@pytest.mark.parametrize(
    "overrides, needle",
    [
        (["task.shaping=true"], "shaping"),
        (["train.max_episode_steps=0"], "set train.max_episode_steps"),
        (["env.kwargs={dynamics: sideways, p: 0.1}"], "exact model has random moves"),
        (
            ["env.id=deepqsq/ContinuousNav-v0", "task.formula=F goal1", "task.unsafe=[]"],
            "motion noise",
        ),
    ],
)
def test_settings_where_the_return_is_no_bound_are_refused(overrides, needle):
    with pytest.raises(ConfigError) as err:
        prepare(load_config(None, _options("dqn.return_bound=true", "train.max_episode_steps=20", *overrides)))
    assert "dqn.return_bound" in str(err.value) and needle in str(err.value)
    assert "\n" not in str(err.value)


def _q_star(run) -> np.ndarray:
    """``Q*[e, s, u]`` of the run's product (deterministic model) by value iteration."""
    m, task, auto = run.env.model, run.product.task, run.product.auto
    S, A, E = m.n_states, m.n_actions, auto.n_states
    nxt = np.zeros((S, A), dtype=np.int64)
    nxt[m.src, m.act] = m.dst
    letter = run.env.letter_of[nxt]  # (S, A)
    ee = np.arange(E)[:, None, None]
    e1 = auto.next[ee, letter[None]]  # (E, S, A)
    reward, discount = task.reward_table[ee, letter[None]], task.discount_table[ee, letter[None]]
    avail = np.concatenate(
        [
            np.broadcast_to(m.available[None], (E, S, A)),
            np.broadcast_to(auto.eps_available[:, None], (E, S, auto.n_eps)),
        ],
        axis=2,
    )
    q = np.zeros((E, S, A + auto.n_eps))
    for _ in range(5000):
        v = np.where(avail, q, -np.inf).max(axis=2)
        new = np.full_like(q, -np.inf)
        new[:, :, :A] = reward + discount * np.where(task.terminal[e1], 0.0, v[e1, nxt[None]])
        for k in range(auto.n_eps):
            to = auto.eps_next[:, k]
            new[:, :, A + k] = np.where((to >= 0)[:, None], task.gamma_F * v[np.maximum(to, 0)], -np.inf)
        new = np.where(avail, new, -np.inf)
        done = np.abs(new[avail] - q[avail]).max() < 1e-12
        q = new
        if done:
            break
    return q


@pytest.mark.parametrize(
    "case, n, counterfactual",
    [("eps", 1, True), ("sink-continue", 3, True), ("recur", 1, True), ("recur", 3, False)],
)
def test_every_bound_is_below_q_star(case, n, counterfactual):
    """The independent truth: no stored bound exceeds the optimal value of its pair."""
    over = [*_case(case), f"dqn.n_step={n}", f"agent.counterfactual={str(counterfactual).lower()}"]
    config = load_config(None, _options(*over, "dqn.return_bound=true", "train.max_episode_steps=20"))
    runner = prepare(config).runner
    runner.begin_episode(1)
    runner.advance(400)
    run = runner.state[0]
    q = _q_star(run)
    n_stored = run.buffer.size
    obs = run.buffer.data["obs"][:n_stored].numpy()
    bound = run.buffer.data["bound"][:n_stored].numpy().astype(np.float64)
    action = run.buffer.data["action"][:n_stored].numpy()
    d = run.env.feature_dim
    state_of = {row.astype(np.float32).tobytes(): s for s, row in enumerate(run.env.table)}
    auto_of = {row.astype(np.float32).tobytes(): e for e, row in enumerate(run.product.automaton_features)}
    s = np.array([state_of[o[:d].tobytes()] for o in obs])
    e = np.array([auto_of[o[d:].tobytes()] for o in obs])
    finite = np.isfinite(bound)
    assert finite.sum() > 100 and (bound[finite] > 0).any()
    excess = bound[finite] - q[e[finite], s[finite], action[finite]]
    assert excess.max() <= 1e-5


def test_a_wrapped_ring_buffer_holds_the_bounds_of_an_unwrapped_one():
    """Slots overwritten before their episode ended get no stale bound."""
    over = [*CASES["sink-continue"], "dqn.n_step=1", "agent.counterfactual=true", "dqn.return_bound=true"]
    over += ["train.max_episode_steps=20"]
    runs = []
    for size in (150, 100_000):  # 150 < the transitions one 20-step episode of 4 copies stores
        runner = prepare(load_config(None, _options(*over, f"dqn.buffer_size={size}", "dqn.batch_size=32"))).runner
        runner.begin_episode(1)
        runner.advance(300)
        runs.append(runner.state[0].buffer)
    small, large = runs
    assert small.added == large.added > 4 * small.capacity
    positions = np.arange(small.added - small.capacity, small.added)
    got = small.data["bound"][positions % small.capacity].numpy()
    want = large.data["bound"][positions].numpy()
    np.testing.assert_array_equal(got, want)
    assert np.isfinite(got).any() and not np.isfinite(got).all()
