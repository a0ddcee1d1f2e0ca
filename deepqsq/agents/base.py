"""The model classes' common part: build, learn, predict, save, load.

A model is one policy for one environment and one task (``train.runs`` is 1), in the
style of Stable-Baselines3::

    model = deepqsq.DQN(env, "F goal & G !hazard", n_envs=4).learn(50_000)
    action, _ = model.predict(obs, info)          # obs, info: deepqsq.ProductEnv's
    model.save("agent.zip"); again = deepqsq.DQN.load("agent.zip", env=env)

Under it is the machinery of ``deepqsq train``: the configuration tree
(:mod:`deepqsq.config`, validated exactly as a YAML file), :func:`deepqsq.training.run.prepare`
and the shared :class:`~deepqsq.training.trainer.Trainer`; a subclass names its learner
(``algorithm``) and the configuration section it owns (``section``).

The saved file (docs/models-api.md, "File format") is a zip archive:

* ``deepqsq-model.json``: ``format`` (``"deepqsq-model"``), ``version``
  (:data:`FORMAT_VERSION`), the algorithm, the environment (its id, observation and
  action spaces) and the task's formula, with which :meth:`Model.load` checks that it
  is loaded for the same environment and task;
* ``config.yaml``: the resolved configuration (``deepqsq train`` reads it as it is);
* ``state.pt``: ``torch.save`` of the learner's state (its networks as torch
  ``state_dict`` s, its tables as arrays; the replay buffer and the environment
  copies are left out) and the
  training progress, so that :meth:`Model.learn` goes on where it stopped.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from deepqsq.agents.observe import ObservationReader
from deepqsq.agents.settings import apply_settings, base_document, resolve
from deepqsq.errors import ConfigError, EnvError

FORMAT = "deepqsq-model"
FORMAT_VERSION = 1
"""1: the first format (manifest, config.yaml, state.pt)."""
MANIFEST, CONFIG, STATE = "deepqsq-model.json", "config.yaml", "state.pt"


def env_kwargs(env: gym.Env) -> dict[str, Any]:
    """The keyword arguments an env made from an id was made with (its spec's, when they
    are plain values a YAML file can hold), for the configuration's ``env.kwargs``.
    """
    spec = env.spec
    kwargs = dict(spec.kwargs) if spec is not None and spec.kwargs else {}
    plain = (bool, int, float, str, type(None), list, tuple, dict)
    return kwargs if all(isinstance(v, plain) for v in kwargs.values()) else {}


def describe_env(env: gym.Env | str | Callable[[], gym.Env]) -> tuple[gym.Env | None, str]:
    """``(made env or None, env id for the configuration)`` of what a user passed."""
    if isinstance(env, str):
        return None, env
    if isinstance(env, gym.Env):
        made = env
    elif callable(env):
        made = env()
        if not isinstance(made, gym.Env):
            raise EnvError(f"the env factory returned a {type(made).__name__}, not a gymnasium.Env")
        from deepqsq.product.batch_env import remember_factory

        remember_factory(made, env)  # copies for vectorised training come from the factory
    else:
        raise EnvError(f"env must be a gymnasium.Env, a function that makes one, or an id; got {type(env).__name__}")
    spec = made.spec
    if spec is not None and spec.id:
        return made, spec.id
    cls = type(made.unwrapped)
    return made, f"object:{cls.__module__}.{cls.__qualname__}"


def learned_safety_available(env: gym.Env) -> bool:
    """Whether deep mode can learn safety values on ``env`` (grids and the navigation
    world: a geometry to learn transitions over); a model's default for
    ``safety.enabled`` where the settings leave it open.
    """
    from deepqsq.contract import describe

    view = describe(env)
    if view.batched is None:
        return False
    try:
        kind = view.batched((), (), 1).kind
    except Exception:  # noqa: BLE001 - an env that cannot say is taken as without geometry
        return False
    return kind in ("grid", "continuous")


def task_section(task: Any) -> dict[str, Any]:
    """The ``task`` section of a :class:`~deepqsq.product.Task` or a formula string."""
    if task is None:
        return {}
    if isinstance(task, str):
        return {"formula": task}
    from deepqsq.product import Task

    if isinstance(task, Task):
        return {
            "formula": task.formula,
            "r_F": task.r_F,
            "gamma_F": task.gamma_F,
            "shaping": task.shaping,
            "on_violation": task.on_violation,
            "on_accept": task.on_accept,
            "unsafe": list(task.unsafe),
            "max_automaton_states": task.max_automaton_states,
        }
    raise ConfigError(f"task must be a deepqsq.Task or an LTL formula string, got {type(task).__name__}")


class Model:
    """A learner over ``env x task`` that you train, query, save and load.

    Args:
        env: A gymnasium environment object (copied for vectorised training: by
            ``gymnasium.make`` of its spec when it has one, else by ``copy.deepcopy``),
            a function that makes one, or an id (``deepqsq/...-v0``, ``explicit:PATH``,
            ``prism:PATH``).
        task: A :class:`~deepqsq.product.Task` or an LTL formula; None: the config's
            task, or the environment's default.
        config: A :class:`~deepqsq.config.Config`, a YAML path or a mapping of sections
            to start from (the settings below override it).
        seed: The seed (``train.seed``).
        out: The run directory (metrics, checkpoints); None: a new temporary directory.
        **settings: Keys of the model's section, ``agent`` or ``train``, or a section
            name with a mapping (:mod:`deepqsq.agents.settings`).

    Raises:
        ConfigError, EnvError, FormulaError, ModelError: Bad input, named on one line.

    """

    algorithm: ClassVar[str] = ""
    """The learner (``agent.kind``)."""
    section: ClassVar[str] = ""
    """The configuration section the model's own keyword arguments go to."""

    def __init__(
        self,
        env: gym.Env | str | Callable[[], gym.Env],
        task: Any = None,
        *,
        config: Any = None,
        seed: int | None = None,
        out: str | os.PathLike | None = None,
        **settings: Any,
    ) -> None:
        made, env_id = describe_env(env)
        doc = base_document(config)
        if made is None:
            from deepqsq.envspec import make_env

            section = doc.get("env", {})
            kwargs = section.get("kwargs", {}) if section.get("id", env_id) == env_id else {}
            made = make_env(env_id, kwargs)
            doc.setdefault("env", {}).update(id=env_id, kwargs=dict(kwargs))
        runs = settings.get("runs", 1)  # a config file's train.runs is replaced by 1
        if runs != 1:
            raise ConfigError(
                f"train.runs = {runs}: a model is one policy (use deepqsq train or compare for several runs)"
            )
        doc = apply_settings(doc, self.section, settings)
        env_section = doc.setdefault("env", {})
        if not isinstance(env, str):
            env_section["id"] = env_id
            env_section["kwargs"] = env_kwargs(made)
        doc.setdefault("task", {}).update(task_section(task))
        if self.algorithm != "tabular" and "enabled" not in doc.get("safety", {}) and "safety" not in settings:
            doc.setdefault("safety", {})["enabled"] = learned_safety_available(made)
        doc.setdefault("agent", {})["kind"] = self.algorithm
        doc.setdefault("train", {})["runs"] = 1
        if seed is not None:
            doc["train"]["seed"] = int(seed)
        self._document = doc
        self._env = made
        self.config = resolve(doc)
        self.out_dir = Path(tempfile.mkdtemp(prefix="deepqsq-model-")) if out is None else Path(out)
        self._fresh = True  # untrained: the first learn may size the schedule
        self._trainer = None
        self._prepare(self.config)

    # ------------------------------------------------------------ parts
    def _prepare(self, config) -> None:
        from deepqsq.training.run import prepare

        self._adopt(prepare(config, self._env))

    def _adopt(self, prep) -> None:
        """Take over what :func:`~deepqsq.training.run.prepare` built."""
        self.config, self._prep = prep.config, prep
        self._rollout_envs: dict[int, Any] = {}
        self.env = prep.env
        self.task = prep.task
        self.learner = prep.runner
        space = prep.env.observation_space
        batch_dim = None
        if prep.model is not None:
            from deepqsq.product.batch_env import make_batch_env

            batch_dim = make_batch_env(prep.env, prep.task, 1).feature_dim
        n_actions = getattr(prep.env.action_space, "n", 1)  # a Box action is one "move"
        self.reader = ObservationReader(space, prep.task, int(n_actions), prep.model, batch_dim)

    @property
    def copies(self) -> int:
        """Environment copies stepped together (``n_envs`` of the model's section, else 1)."""
        return int(getattr(getattr(self.config, self.section, None), "n_envs", 1))

    @property
    def num_env_steps(self) -> int:
        """Environment steps trained so far (ε-moves do not count)."""
        return 0 if self._trainer is None else int(sum(self._trainer.progress.env_steps))

    @classmethod
    def from_prepared(cls, prep, out_dir: str | os.PathLike) -> Model:
        """The model of a run ``deepqsq train`` made (``train.runs`` 1): what
        ``deepqsq train --save-model`` saves.
        """
        from deepqsq.config import to_dict

        if prep.config.train.runs != 1:
            raise ConfigError(f"train.runs = {prep.config.train.runs}: a model file holds one run")
        model = cls.__new__(cls)
        model._document, model._env = to_dict(prep.config), prep.env
        model.out_dir, model._fresh, model._trainer = Path(out_dir), False, None
        model._adopt(prep)
        if (model.out_dir / "checkpoint.pkl").exists():  # the run's progress: learn goes on from it
            from deepqsq.training.trainer import Trainer

            blob = Trainer.read_checkpoint(model.out_dir)
            model._resume_trainer(blob["progress"], prep.config.train.episodes)
        return model

    # ----------------------------------------------------------- learn
    def learn(self, total_env_steps: int, callbacks: Sequence[Any] = (), progress_bar: bool = False) -> Model:
        """Train for about ``total_env_steps`` more steps; call again to train further.

        The budget is rounded up to whole episodes of ``train.steps_per_episode``
        product steps times :attr:`copies` (a product step is an environment step or an
        ε-move, so the environment steps can be fewer: :attr:`num_env_steps` counts
        them). The first call sets the length of the exploration schedule
        (``train.episodes``); later calls continue it.

        Args:
            total_env_steps: The budget of this call.
            callbacks: :class:`~deepqsq.training.callbacks.Callback` objects.
            progress_bar: Show a progress bar.

        Returns:
            The model itself.

        """
        if not isinstance(total_env_steps, int | np.integer) or total_env_steps < 1:
            raise ConfigError(f"total_env_steps = {total_env_steps!r} must be a positive integer")
        block = self.config.train.steps_per_episode * self.copies
        episodes = max(1, math.ceil(int(total_env_steps) / block))
        from deepqsq.training.callbacks import RunInfo

        if self._trainer is None and self._fresh:
            if episodes != self.config.train.episodes:
                doc = dict(self._document)
                doc["train"] = {**doc.get("train", {}), "episodes": episodes}
                self._document = doc
                self._prepare(resolve(doc))
            self._trainer = self._new_trainer(episodes)
        elif self._trainer is None:  # trained elsewhere, without its progress: continue its schedule
            done = self.config.train.episodes
            self._trainer = self._new_trainer(done + episodes)
            self._trainer.progress.episode = done + 1
        else:
            self._trainer.episodes += episodes
            self._trainer.progress.done = False
        tr = self._trainer
        tr.show_progress = progress_bar
        tr.callbacks = list(callbacks)
        tr.info = RunInfo(
            config=self.config, out_dir=self.out_dir, learner=self.learner, first_episode=tr.progress.episode
        )
        tr.run()
        return self

    # --------------------------------------------------------- predict
    def scores(self, obs: Any, info: dict[str, Any] | None = None, safe: bool | None = None) -> np.ndarray:
        """float ``(n, U)``: what the model ranks the product actions by at these
        observations (Q, or Eq. 25's ``Q + beta Q_s`` with ``safe``; PPO: the
        policy's log-probabilities), ``-inf`` where an action is unavailable.
        """
        d = self.reader.read(obs, info)
        s = self._scores(d, self._safe(safe))
        return np.where(d.mask, s, -np.inf)

    def predict(
        self,
        observation: Any,
        info: dict[str, Any] | None = None,
        deterministic: bool = True,
        safe: bool | None = None,
        rng: np.random.Generator | None = None,
    ) -> tuple[Any, None]:
        """The action for a product observation (or a batch), as Stable-Baselines3's
        ``predict``; stateless (the automaton state is part of the observation).

        Args:
            observation: ``ProductEnv``'s observation (Dict or flat), or a batch of them.
            info: The info returned with it (its ``action_mask``; for environments
                with an exact model its ``state``).
            deterministic: The greedy action (the first of tied ones); False: ε-greedy
                with ε = ``explore.end`` (Q-learners) or drawn from the softmax of the
                scores (PPO: its policy, with ``safe`` re-weighted by ``beta Q_s``).
            safe: Rank by Eq. 25 (``argmax Q + beta Q_s``), the rule the agent acts by
                once exploration ends; None: when the configuration enables safety values.
            rng: The generator for ``deterministic=False`` (None: a fresh one).

        Returns:
            ``(action, None)``: an int for one observation, an int64 array ``(n,)`` for a
            batch (the second entry is Stable-Baselines3's recurrent state).

        Raises:
            EnvError: For an observation of the wrong shape, named on one line.

        """
        from deepqsq.learners.scoring import greedy_first

        d = self.reader.read(observation, info)
        scores = np.asarray(self._scores(d, self._safe(safe)), dtype=np.float64)
        if deterministic:
            actions = greedy_first(scores, d.mask)
        else:
            actions = self._sample(scores, d.mask, rng if rng is not None else np.random.default_rng())
        actions = self._finish(d, np.asarray(actions, dtype=np.int64))
        if d.single:
            single = {k: v[0] for k, v in actions.items()} if isinstance(actions, dict) else int(actions[0])
            return single, None
        return actions, None

    def _finish(self, d, actions: np.ndarray):
        """The product actions as the product takes them (PPO: a Box action's values)."""
        return actions

    def _safe(self, safe: bool | None) -> bool:
        return bool(self.config.safety.enabled) if safe is None else bool(safe)

    def _scores(self, d, safe: bool) -> np.ndarray:
        """The learner's scores through its evaluation contract."""
        from deepqsq.learners.evaluation import product_scores

        if d.state is not None:
            return product_scores(self.learner, 0, d.state, d.e, safe)
        import torch

        from deepqsq.product.vector import VectorProduct

        batch = self._rollout_envs.get(len(d.e))
        if batch is None:  # copies of the environment to score in, made once per batch size
            batch = self._rollout_envs[len(d.e)] = self.learner.rollout_env(0, len(d.e))
        place = getattr(batch, "place", None)
        if place is None:
            raise EnvError(f"predict is not available for {self.config.env.id!r}: its batched form cannot be placed")
        place(d.features)
        product = VectorProduct(batch, self.task)
        product.e[:] = d.e
        return self.learner.rollout_scores(0, product, safe, torch.Generator().manual_seed(0))

    def _sample(self, scores: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A non-greedy draw: ε-greedy with ε = ``explore.end`` (Q-learners; PPO
        overrides it with its policy).
        """
        from deepqsq.learners.scoring import greedy_first

        eps = float(self.config.explore.end)
        greedy = greedy_first(scores, mask)
        out = np.empty(len(scores), dtype=np.int64)
        for i, row in enumerate(mask):
            if rng.random() < eps:
                out[i] = rng.choice(np.flatnonzero(row))
            else:
                out[i] = greedy[i]
        return out

    # ------------------------------------------------------ evaluation
    def evaluate_exact(self) -> dict[str, Any]:
        """The exact evaluation ``deepqsq train`` writes into ``summary.json``
        (environments with an exact model: Pmax, the greedy and safe greedy policies'
        satisfaction with their guarantee, horizon metrics), else its Monte Carlo part.
        """
        from deepqsq.training.evaluation import Evaluation

        entries, _ = Evaluation(self.learner, self.config).final()
        return entries

    # -------------------------------------------------------- save/load
    def save(self, path: str | os.PathLike) -> Path:
        """Write the model to ``path`` (a zip archive; module docstring), atomically."""
        import torch

        from deepqsq import __version__
        from deepqsq.config import dump_yaml
        from deepqsq.io import write_bytes_atomic

        state = {
            "learner": _without_buffers(self.learner.state_dict()),
            "progress": None if self._trainer is None else self._trainer.progress,
            "episodes": None if self._trainer is None else self._trainer.episodes,
        }
        raw = io.BytesIO()
        torch.save(state, raw)
        manifest = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "deepqsq": __version__,
            "algorithm": self.algorithm,
            "env": self.config.env.id,
            "observation_space": str(self.env.observation_space),
            "action_space": str(self.env.action_space),
            "formula": self.task.ldgba.formula,
            "env_steps": self.num_env_steps,
        }
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(MANIFEST, json.dumps(manifest, indent=2))
            z.writestr(CONFIG, dump_yaml(self.config))
            z.writestr(STATE, raw.getvalue())
        dest = Path(path)
        write_bytes_atomic(dest, buf.getvalue())
        return dest

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        env: gym.Env | str | Callable[[], gym.Env] | None = None,
        task: Any = None,
        out: Any = None,
    ) -> Model:
        """A model written by :meth:`save`, ready to predict and to learn further.

        Args:
            path: The file.
            env: The environment (required for a model trained on an environment object;
                otherwise its id is made again). It must have the saved observation and
                action spaces.
            task: The task it is meant for (a formula or :class:`~deepqsq.product.Task`),
                checked against the saved one; None: the saved task.
            out: The run directory of further training (None: a temporary one).

        Raises:
            ConfigError: For a file that is not a deepqsq model of this algorithm and
                format version, or an environment or task other than the saved one.

        """
        import torch
        import yaml

        manifest, config_text, raw = _read_archive(Path(path))
        if manifest.get("algorithm") != cls.algorithm:
            raise ConfigError(
                f"{path}: a {manifest.get('algorithm')!r} model; load it with its own class, not {cls.__name__}"
            )
        saved_env = manifest["env"]
        if env is None:
            if saved_env.startswith("object:"):
                raise ConfigError(f"{path}: trained on an environment object ({saved_env[7:]}); pass env= to load it")
            env = saved_env
        model = cls.__new__(cls)
        made, env_id = describe_env(env)
        doc = yaml.safe_load(config_text)
        if env_id != saved_env:
            raise ConfigError(f"{path}: the model was saved for environment {saved_env!r}, not {env_id!r}")
        saved_kwargs = doc.get("env", {}).get("kwargs") or {}
        given = env_kwargs(made) if made is not None and made.spec is not None else {}
        if any(k in saved_kwargs and saved_kwargs[k] != v for k, v in given.items()):  # a key left out is a default
            raise ConfigError(
                f"{path}: the model was saved for {saved_env!r} with {saved_kwargs}, this one has {env_kwargs(made)}"
            )
        model._document, model._env = doc, made
        model.config = resolve(doc)
        model.out_dir = Path(tempfile.mkdtemp(prefix="deepqsq-model-")) if out is None else Path(out)
        model._fresh, model._trainer = False, None
        model._prepare(model.config)
        if task is not None:
            from deepqsq.product import Task

            wanted = Task.make(task).ldgba.formula
            if wanted != manifest["formula"]:
                raise ConfigError(f"{path}: the model was trained for the task {manifest['formula']!r}, not {wanted!r}")
            saved_task = doc.get("task", {})
            for key, value in task_section(task).items():
                have = saved_task.get(key)
                if key != "formula" and have is not None and _plain(have) != _plain(value):
                    raise ConfigError(f"{path}: the model was trained with task.{key} = {have}, not {value}")
        for what, have in (
            ("observation_space", model.env.observation_space),
            ("action_space", model.env.action_space),
        ):
            if str(have) != manifest[what]:
                raise ConfigError(
                    f"{path}: the model was saved for an environment with {what.replace('_', ' ')} "
                    f"{manifest[what]}, this one has {have}"
                )
        try:
            state = torch.load(io.BytesIO(raw), weights_only=False)
            model.learner.load_state_dict(state["learner"])
        except Exception as exc:  # noqa: BLE001 - a damaged file is one problem for the user
            raise ConfigError(f"{path}: unreadable model state ({type(exc).__name__})") from None
        if state.get("progress") is not None:
            model._resume_trainer(state["progress"], state["episodes"])
        return model

    def _resume_trainer(self, progress, episodes: int) -> None:
        self._trainer = self._new_trainer(episodes)
        self._trainer.progress = progress

    def _new_trainer(self, episodes: int):
        """The shared trainer over this model's learner (no checkpoint files: a model is
        saved by :meth:`save`).
        """
        from deepqsq.config import dump_yaml
        from deepqsq.training.evaluation import COLUMNS, Evaluation
        from deepqsq.training.trainer import Trainer

        return Trainer(
            self.learner,
            episodes,
            self.config.train.steps_per_episode,
            self.out_dir,
            dump_yaml(self.config),
            checkpoint_every=self.config.train.checkpoint_every,
            checkpoints=False,
            evaluate=Evaluation(self.learner, self.config).periodic,
            eval_every=self.config.train.eval_every,
            evaluation_columns=COLUMNS,
        )


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _without_buffers(state: dict) -> dict:
    """The learner state without replay buffers and environment copies (a deep run's
    ``buffer`` and ``env`` entries: the first is large, the second would pickle the
    user's environment class into the file).
    """
    runs = state.get("runs")
    if not isinstance(runs, list):
        return state
    out = dict(state)
    dropped = ("buffer", "env")
    out["runs"] = [{**r, **{k: None for k in dropped if k in r}} if isinstance(r, dict) else r for r in runs]
    return out


def _read_archive(path: Path) -> tuple[dict, str, bytes]:
    try:
        with zipfile.ZipFile(path) as z:
            manifest = json.loads(z.read(MANIFEST))
            return _checked(manifest, path), z.read(CONFIG).decode(), z.read(STATE)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{path}: not a deepqsq model file ({type(exc).__name__})") from None


def _checked(manifest: Any, path: Path) -> dict:
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ConfigError(f"{path}: not a deepqsq model file")
    if manifest.get("version") != FORMAT_VERSION:
        raise ConfigError(
            f"{path}: model format version {manifest.get('version')}, this deepqsq reads version {FORMAT_VERSION}"
        )
    return manifest
