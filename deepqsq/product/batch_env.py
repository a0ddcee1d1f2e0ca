"""Batched environments for the deep learner: numeric features, labels, a transition law.

A :class:`BatchEnv` holds ``n`` copies of an environment and advances the rows it is
told to, with the run's own random generator. It exposes what the product and the
networks need: per-row features (the network input), letters over the task's
propositions, the available actions, the unsafe flag, and, for learned safety
values, a description of its geometry (:attr:`BatchEnv.kind`):

* ``grid``: states are cells; displacements are the 5 moves stay, up, down, left,
  right (:class:`ModelBatchEnv` over a grid world);
* ``continuous``: states are positions; displacements are 2-D vectors
  (the navigation world's ``envs.nav.batch.NavBatchEnv``);
* ``model``: an exact model without geometry (learned safety values unavailable);
* ``generic``: any gymnasium environment, copies stepped one by one
  (:class:`GymBatchEnv`; learned safety values unavailable);
* ``water``: the Water world's copies (``envs.rm.water_batch.WaterBatchEnv``).

Worlds whose rows carry a bit mask of their own labels (the navigation and Water
worlds) share :class:`LabelMaskRows`: the mask is looked up in tables built once by
:func:`label_mask_tables`.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from deepqsq.errors import EnvError
from deepqsq.models.mdp import ExplicitMDP
from deepqsq.rng import uniforms

STAY_UP_DOWN_LEFT_RIGHT = np.array([(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int64)


class BatchEnv(Protocol):
    """``n`` copies of an environment stepped together (see the module docstring).

    Everything the product, the learners, evaluation and prediction call is listed
    here. Beyond it, a batched environment of a given :attr:`kind` carries the geometry
    that learned safety values read (:class:`GridRows`, :class:`ContinuousRows`).
    """

    n: int
    """Rows."""
    n_actions: int
    """Environment actions (1 for a ``Box`` action: "move", its value in ``env_actions``)."""
    feature_dim: int
    """Width of :meth:`features`."""
    kind: str
    """``grid``, ``continuous``, ``model``, ``generic`` or ``water`` (module docstring)."""

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        """Start the given rows anew (``rng``: a generator, or for model rows a
        :class:`~deepqsq.rng.UniformStreams` of one stream per row).
        """

    def step(
        self, actions: np.ndarray, rows: np.ndarray, rng: np.random.Generator, env_actions: np.ndarray | None = None
    ) -> None:
        """Apply available env actions to the given rows (others stay); ``env_actions``:
        float ``(n, action_dim)``, the values of a ``Box`` action (then ``action_dim``
        is an attribute too).
        """

    def features(self) -> np.ndarray:
        """float32 ``(n, feature_dim)``."""

    def letters(self) -> np.ndarray:
        """int64 ``(n,)``: the letters of the current states over the task's propositions."""

    def available(self) -> np.ndarray:
        """bool ``(n, n_actions)``."""

    def unsafe(self) -> np.ndarray:
        """bool ``(n,)``: the current state carries an unsafe label."""

    def truncated(self) -> np.ndarray:
        """bool ``(n,)``: the last :meth:`step` cut the row's episode off (a time limit
        of the wrapped environment, not a terminal state); all False for environments
        without one.
        """

    def resized(self, n: int) -> BatchEnv:
        """Fresh rows of the same environment (``n`` of them), for evaluation rollouts."""

    def snapshot(self) -> dict:
        """The rows' state (for checkpoints)."""

    def restore(self, snap: dict) -> None:
        """Restore :meth:`snapshot`."""


class GridRows(BatchEnv, Protocol):
    """``kind == "grid"``: rows are model states of a grid world."""

    model: ExplicitMDP
    state: np.ndarray
    """int64 ``(n,)``: the rows' model states."""
    table: np.ndarray
    """float32 ``(S, feature_dim)``: the features of every state."""
    cells: np.ndarray
    neighbour: np.ndarray
    """int64 ``(S, 5)``: the state one move (stay, up, down, left, right) away."""

    def displacement_class(self, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        """int ``(m,)``: which of the five moves led from ``s0`` to ``s1``."""

    def moves_since(self, before: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(zeros (m, 2), displacement classes (m,))`` since the snapshot ``before``."""


class ContinuousRows(BatchEnv, Protocol):
    """``kind == "continuous"``: rows are positions (the navigation world)."""

    pos: np.ndarray
    """float ``(n, 2)``."""

    def moves_since(self, before: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(displacement vectors (m, 2), classes (m,) zeros)`` since the snapshot ``before``."""

    def place(self, features: np.ndarray) -> None:
        """Put the rows where these features (observations) say (for prediction)."""


def label_mask_tables(names: Sequence[str], aps: Sequence[str], unsafe: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """For every bit mask over a world's label ``names``: its letter over the task's
    propositions ``aps`` and whether it carries an ``unsafe`` label.

    Returns:
        int64 ``(2**len(names),)`` letters and bool ``(2**len(names),)`` unsafe flags.

    """
    size = 1 << len(names)
    letter_of = np.zeros(size, dtype=np.int64)
    unsafe_of = np.zeros(size, dtype=bool)
    bad = set(unsafe)
    for m in range(size):
        labels = {p for i, p in enumerate(names) if (m >> i) & 1}
        letter_of[m] = sum(1 << i for i, p in enumerate(aps) if p in labels)
        unsafe_of[m] = bool(labels & bad)
    return letter_of, unsafe_of


class LabelMaskRows:
    """The label side of a :class:`BatchEnv` whose rows hold a label bit mask
    ``_mask`` (int64 ``(n,)``), looked up in ``letter_of`` / ``unsafe_of``
    (:func:`label_mask_tables`); every action is available (``_available``) and
    nothing truncates.
    """

    n: int
    letter_of: np.ndarray
    unsafe_of: np.ndarray
    _mask: np.ndarray
    _available: np.ndarray

    def letters(self) -> np.ndarray:
        return self.letter_of[self._mask]

    def available(self) -> np.ndarray:
        return self._available

    def unsafe(self) -> np.ndarray:
        return self.unsafe_of[self._mask]

    def truncated(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)


class ModelBatchEnv:
    """Copies of an exact model; states are model state indices.

    Args:
        model: The exact model.
        aps: The task's propositions (letter bit order).
        unsafe: The task's unsafe labels.
        n: Number of copies.
        features: float32 ``(S, d)``: the network input per state.
        cells: int ``(S, 2)`` cell of each state for grid worlds (enables ``kind="grid"``).

    """

    def __init__(
        self,
        model: ExplicitMDP,
        aps: Sequence[str],
        unsafe: Sequence[str],
        n: int,
        features: np.ndarray,
        cells: np.ndarray | None = None,
    ) -> None:
        self.model = model
        self.n = int(n)
        self.n_actions = model.n_actions
        self.table = np.asarray(features, dtype=np.float32)
        self.feature_dim = self.table.shape[1]
        self.letter_of = model.letters(aps)
        self.unsafe_of = model.label_mask(unsafe)
        self.state = np.zeros(self.n, dtype=np.int64)
        self.kind = "grid" if cells is not None else "model"
        self.cells = None if cells is None else np.asarray(cells, dtype=np.int64)
        if self.cells is not None:
            index = {tuple(c): i for i, c in enumerate(self.cells.tolist())}
            # neighbour[s, d]: the state one displacement d away (s itself where blocked).
            nb = np.empty((model.n_states, len(STAY_UP_DOWN_LEFT_RIGHT)), dtype=np.int64)
            for s, (r, c) in enumerate(self.cells.tolist()):
                for d, (dr, dc) in enumerate(STAY_UP_DOWN_LEFT_RIGHT.tolist()):
                    nb[s, d] = index.get((r + dr, c + dc), s)
            self.neighbour = nb

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        self.state[rows] = self.model.sample_start(uniforms(rng, rows))

    def step(self, actions: np.ndarray, rows: np.ndarray, rng: np.random.Generator) -> None:
        s = self.state[rows]
        a = actions[rows]
        ok = self.model.available[s, a]
        nxt = self.model.sample_next(s, np.where(ok, a, 0), uniforms(rng, rows))
        self.state[rows] = np.where(ok, nxt, s)

    def features(self) -> np.ndarray:
        return self.table[self.state]

    def letters(self) -> np.ndarray:
        return self.letter_of[self.state]

    def available(self) -> np.ndarray:
        return self.model.available[self.state]

    def unsafe(self) -> np.ndarray:
        return self.unsafe_of[self.state]

    def truncated(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

    def displacement_class(self, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        """int ``(m,)``: which of stay/up/down/left/right led from ``s0`` to ``s1`` (grids)."""
        d = self.cells[s1] - self.cells[s0]
        codes = (d[:, 0] + 1) * 3 + (d[:, 1] + 1)
        lookup = np.full(9, 0, dtype=np.int64)
        for k, (dr, dc) in enumerate(STAY_UP_DOWN_LEFT_RIGHT.tolist()):
            lookup[(dr + 1) * 3 + (dc + 1)] = k
        return lookup[codes]

    def moves_since(self, before: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grids: the move (stay, up, down, left, right) each row made since the
        snapshot ``before`` (displacement vectors are zero); other models: zeros.
        """
        m = len(rows)
        if self.cells is None:
            return np.zeros((m, 2), np.float32), np.zeros(m, np.int64)
        return np.zeros((m, 2), np.float32), self.displacement_class(before["state"][rows], self.state[rows])

    def resized(self, n: int) -> ModelBatchEnv:
        """A fresh copy with ``n`` rows (shares the model and tables)."""
        clone = ModelBatchEnv.__new__(ModelBatchEnv)
        clone.__dict__.update(self.__dict__)
        clone.n = int(n)
        clone.state = np.zeros(clone.n, dtype=np.int64)
        return clone

    def snapshot(self) -> dict:
        return {"state": self.state.copy()}

    def restore(self, snap: dict) -> None:
        self.state[...] = snap["state"]


def make_batch_env(env, task, n: int) -> BatchEnv:
    """The batched version of a made environment.

    An environment that implements ``batched`` (:mod:`deepqsq.contract`: the grid
    worlds, explicit models and the navigation world) makes its own array copies; any
    other gymnasium environment runs as ``n`` copies (:class:`GymBatchEnv`, labels in
    ``info["labels"]``), made by :func:`copier`.

    Raises:
        EnvError: For an environment that cannot be copied, or with a non-numeric
            observation space, or an action space neither Discrete nor a bounded Box.

    """
    from deepqsq.contract import describe

    view = describe(env)
    batch = view.batched(task.ldgba.aps, task.unsafe, n) if view.batched is not None else None
    if batch is not None:
        return batch
    factory = copier(env)
    return GymBatchEnv([factory() for _ in range(n)], task.ldgba.aps, task.unsafe, task.ldgba.letter, factory)


_FACTORIES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""Environments made by a user's factory, with the factory (:func:`remember_factory`)."""


def remember_factory(env, factory: Callable[[], Any]) -> None:
    """Record that ``env`` was made by ``factory``: :func:`copier` then makes copies with it."""
    _FACTORIES[env] = factory


def copier(env) -> Callable[[], Any]:
    """A function that makes one more copy of ``env``: the factory that made it
    (:func:`remember_factory`), else ``gymnasium.make`` of its spec when it was made from
    a registered id and its spec can be made again, else a deep copy of the object as it
    was handed over (a user's own environment class needs no registration).

    Raises:
        EnvError: If the environment can be copied none of these ways.

    """
    factory = _FACTORIES.get(env)
    if factory is not None:
        return factory
    spec = getattr(env, "spec", None)
    if spec is not None:
        import gymnasium as gym

        try:  # a user's wrapper around a registered env may not be re-makeable from the spec
            gym.make(spec, disable_env_checker=True).close()
        except Exception:  # noqa: BLE001, S110 - then copy the object instead
            pass
        else:
            return lambda: gym.make(spec, disable_env_checker=True)
    import copy

    try:
        template = copy.deepcopy(env)
    except Exception as exc:  # noqa: BLE001 - any failure to copy is the same problem for the user
        raise EnvError(
            f"cannot copy the environment {type(env).__name__} for vectorised training ({type(exc).__name__}: "
            f"{exc}); pass a factory (a function that makes one) instead"
        ) from None
    return lambda: copy.deepcopy(template)


class GymBatchEnv:
    """Copies of any gymnasium environment with numeric observations and labels in ``info``.

    The bring-your-own-environment path of deep mode: each copy is a plain
    ``gymnasium.Env`` with a ``Discrete`` or a ``Box`` action space whose ``reset`` and ``step``
    put the labels of the state entered in ``info["labels"]`` (an iterable of
    proposition names). Observations become features: ``Discrete`` one-hot, ``Box``
    and ``MultiBinary`` flattened to float32. The copies are stepped one after another
    (no geometry, so learned safety values are unavailable: ``kind = "generic"``).

    LTL is read over infinite words, so a copy whose environment *terminates* is
    continued as the absorbing stutter of its terminal state (the usual finite-trace
    extension): it is no longer stepped, its features and labels repeat, and the
    automaton goes on reading that letter (a task met in the terminal state, such as
    ``F goal`` with a terminating goal, keeps collecting its reward; one that is not
    met never will be). A *truncated* copy shows in :attr:`last_truncated`, which the
    product reports as a cut-off (no terminal flag, the run waits for the next episode).

    A ``Box`` action space (continuous actions, PPO's squashed Gaussian head) shows as
    one environment action, "move" (``n_actions = 1``), whose value comes separately:
    :attr:`action_dim` is the Box's size (0 for ``Discrete``), :attr:`action_low` and
    :attr:`action_high` its bounds, and :meth:`step` takes the values of the rows in
    ``env_actions`` (float ``(n, action_dim)``, in the Box's own scale).

    Args:
        envs: ``n`` environment copies.
        aps: The task's propositions; unsafe: its unsafe labels.
        letter: Maps an iterable of labels to a letter (``task.ldgba.letter``).
        factory: Makes one more copy (for :meth:`resized`, used by Monte Carlo
            evaluation); ``None``: resizing is unavailable.

    Raises:
        EnvError: For an action space neither Discrete nor a bounded Box, or a non-numeric observation space.

    """

    kind = "generic"

    def __init__(self, envs: Sequence, aps: Sequence[str], unsafe: Sequence[str], letter, factory=None) -> None:
        import gymnasium as gym

        if not envs:
            raise EnvError("GymBatchEnv needs at least one environment")
        self.envs = list(envs)
        self.n = len(self.envs)
        space = self.envs[0].observation_space
        act = self.envs[0].action_space
        box = isinstance(act, gym.spaces.Box)
        if not (isinstance(act, gym.spaces.Discrete) or box):
            raise EnvError(f"deep mode needs a Discrete or Box action space, got {type(act).__name__}")
        if box and not (np.isfinite(act.low).all() and np.isfinite(act.high).all()):
            raise EnvError("deep mode needs a Box action space with finite bounds (the Gaussian head is squashed)")
        if isinstance(space, gym.spaces.Discrete):
            self._encode = lambda obs: np.eye(space.n, dtype=np.float32)[int(obs) - space.start]
            self.feature_dim = int(space.n)
        elif isinstance(space, gym.spaces.Box | gym.spaces.MultiBinary) and np.issubdtype(space.dtype, np.number):
            self._encode = lambda obs: np.asarray(obs, dtype=np.float32).ravel()
            self.feature_dim = int(np.prod(space.shape))
        else:
            raise EnvError(
                f"observation space {type(space).__name__} is not numeric; deep mode needs Discrete, Box or MultiBinary"
            )
        self.n_actions = 1 if box else int(act.n)
        self._offset = 0 if box else int(act.start)
        self.action_dim = int(np.prod(act.shape)) if box else 0
        self.action_low = act.low.ravel().astype(np.float64) if box else None
        self.action_high = act.high.ravel().astype(np.float64) if box else None
        self._action_shape = act.shape
        self._letter = letter
        self._aps = tuple(aps)
        self._unsafe = frozenset(unsafe)
        self._factory = factory
        self._feats = np.zeros((self.n, self.feature_dim), dtype=np.float32)
        self._letters = np.zeros(self.n, dtype=np.int64)
        self._is_unsafe = np.zeros(self.n, dtype=bool)
        self._available = np.ones((self.n, self.n_actions), dtype=bool)
        self.absorbed = np.zeros(self.n, dtype=bool)
        self.last_truncated = np.zeros(self.n, dtype=bool)

    def _record(self, i: int, obs, info: dict) -> None:
        labels = info.get("labels", ())
        if isinstance(labels, str):
            labels = (labels,)
        self._feats[i] = self._encode(obs)
        self._letters[i] = self._letter(labels)
        self._is_unsafe[i] = bool(self._unsafe.intersection(labels))

    def reset(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        seeds = rng.integers(0, 2**31 - 1, size=len(rows))
        for i, seed in zip(rows, seeds, strict=True):
            obs, info = self.envs[i].reset(seed=int(seed))
            self._record(int(i), obs, info)
        self.absorbed[rows] = False
        self.last_truncated[rows] = False

    def step(
        self, actions: np.ndarray, rows: np.ndarray, rng: np.random.Generator, env_actions: np.ndarray | None = None
    ) -> None:
        if self.action_dim and env_actions is None:
            raise EnvError("this environment has a Box action space: step needs env_actions")
        self.last_truncated[:] = False
        for i in rows:
            if self.absorbed[i]:
                continue  # stutter: the terminal state repeats
            if self.action_dim:
                value = np.asarray(env_actions[i], dtype=np.float64).reshape(self._action_shape)
                obs, _, term, trunc, info = self.envs[i].step(value.astype(self.envs[i].action_space.dtype))
            else:
                obs, _, term, trunc, info = self.envs[i].step(int(actions[i]) + self._offset)
            self._record(int(i), obs, info)
            self.absorbed[i] = bool(term)
            self.last_truncated[i] = bool(trunc) and not term

    def features(self) -> np.ndarray:
        return self._feats

    def letters(self) -> np.ndarray:
        return self._letters

    def available(self) -> np.ndarray:
        return self._available

    def unsafe(self) -> np.ndarray:
        return self._is_unsafe

    def truncated(self) -> np.ndarray:
        return self.last_truncated.copy()

    def place(self, features: np.ndarray) -> None:
        """Show the rows as being in the states with these features (float32
        ``(n, feature_dim)``), for scoring them (:meth:`deepqsq.agents.Model.predict`);
        the copies themselves are not moved.
        """
        self._feats[...] = features

    def resized(self, n: int) -> GymBatchEnv:
        """``n`` fresh copies from the factory."""
        if self._factory is None:
            raise EnvError("this GymBatchEnv has no factory, so it cannot make more copies")
        envs = [self._factory() for _ in range(int(n))]
        return GymBatchEnv(envs, self._aps, self._unsafe, self._letter, self._factory)

    def snapshot(self) -> dict:
        """Deep copies of the environments and the row arrays (for checkpoints)."""
        import copy

        try:
            envs = copy.deepcopy(self.envs)
        except Exception as exc:  # noqa: BLE001 - any copy failure has the same remedy
            raise EnvError(f"the environment cannot be copied for a checkpoint: {exc}") from None
        arrays = ("_feats", "_letters", "_is_unsafe", "absorbed", "last_truncated")
        return {"envs": envs, **{k: getattr(self, k).copy() for k in arrays}}

    def restore(self, snap: dict) -> None:
        self.envs = snap["envs"]
        for k, v in snap.items():
            if k != "envs":
                getattr(self, k)[...] = v
