"""The update schedule of a deep run: when and how often the networks learn.

Every ``dqn.train_freq`` vector steps, once the run has taken
``dqn.learning_starts`` environment steps (all copies; with counterfactual replay
the buffer fills several times faster, so the buffer size would start learning
early) and holds a batch: ``dqn.gradient_steps`` Double DQN updates
(:meth:`~deepqsq.deep.dqn.DQN.update`) and, with learned safety values, as many
updates of the safety networks (:meth:`~deepqsq.deep.safety.LearnedSafety.update`),
each on a fresh batch drawn with the run's generator (:meth:`DeepRun.sample`: with
``dqn.elite_episodes``, part of it from the run's best episodes). With a plan
(:mod:`deepqsq.deep.plan`) each Double DQN update also fits a batch of planned values;
with ``dqn.prioritized`` the update's errors become the drawn transitions' priorities
(:mod:`deepqsq.deep.priority`); with a novelty bonus (:mod:`deepqsq.deep.novelty`) the same batch trains the predictor
and, on the intrinsic rewards of that forward pass, ``Q_int``. With
``dqn.lr_decay_steps`` the Q-network's learning rate is set before the updates, by
:func:`~deepqsq.deep.schedule.linear_schedule` of the run's environment steps (from
``dqn.lr_decay_start`` on).
"""

from __future__ import annotations

from deepqsq.deep.novelty import intrinsic_batch
from deepqsq.deep.run_state import DeepRun
from deepqsq.deep.schedule import linear_schedule


def maybe_update(run: DeepRun, cfg, device) -> int:
    """Run the updates due after the run's latest vector step; returns how many.

    Args:
        run: The run.
        cfg: The ``dqn`` configuration section.
        device: Where batches go.

    """
    ready = run.env_steps >= cfg.learning_starts and run.buffer.size >= cfg.batch_size
    if not ready or run.vector_steps % cfg.train_freq:
        return 0
    if cfg.lr_decay_steps:
        run.dqn.set_lr(linear_schedule(cfg.lr, cfg.lr_end, run.env_steps, cfg.lr_decay_steps, cfg.lr_decay_start))
    for _ in range(cfg.gradient_steps):
        batch = run.sample(cfg.batch_size, device)
        planned = run.plan.batch(cfg.batch_size, run.rng, run.product, device) if run.plan and run.plan.ready else None
        run.dqn.update(batch, planned)
        if batch.slot is not None:
            run.buffer.reprioritize(batch.slot, run.dqn.td_error.cpu().numpy())
        if run.novelty is not None:
            r_int = run.novelty.update(batch.next_obs)  # the rewards before the predictor's step
            run.q_int.update(intrinsic_batch(batch, r_int, *run.bonus))
        if run.safety is not None:
            run.safety.update(batch)
    return cfg.gradient_steps
