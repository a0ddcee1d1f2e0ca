"""The PPO update of one rollout: GAE, then epochs of minibatch steps on ``ClipPPOLoss``.

Per rollout: the value network scores every stored state and next state; GAE with
the per-step discount (:func:`deepqsq.ppo.rollout.gae`) gives advantages and value
targets; the steps of copies that were waiting (terminated, not stepped) are left
out; then ``ppo.epochs`` passes over a permutation drawn from the run's generator,
in minibatches of ``ppo.minibatch_size`` (the last one smaller), each one Adam step
on ``loss_objective + loss_critic + loss_entropy`` of torchrl's ``ClipPPOLoss``
(clipped surrogate, ``value_coef`` times the squared value error, ``entropy_coef``
times the negative entropy), gradients clipped to ``ppo.max_grad_norm``. With
learned safety values, each minibatch's environment moves also train the safety
networks (Eq. 22-23), as the DQN runner does with its replay minibatches.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from deepqsq.ppo.rollout import gae


def update(run, cfg) -> dict[str, float]:
    """One PPO update of ``run`` (a :class:`~deepqsq.ppo.run_state.PPORun`) on its full
    rollout, which is then cleared.

    Returns:
        Means over the minibatch steps of the loss terms, the clip fraction and the
        approximate KL divergence (for logs and tests).

    """
    from tensordict import TensorDict

    dev = run.device
    data = {k: torch.as_tensor(v[: run.rollout.t], device=dev) for k, v in run.rollout.data.items()}
    with torch.no_grad():
        value = run.critic(data["obs"]).squeeze(-1)
        next_value = run.critic(data["next_obs"]).squeeze(-1)
    valid = data["valid"]
    adv, target = gae(
        data["reward"],
        data["discount"],
        value,
        next_value,
        data["done"] | ~valid,
        data["terminated"] | ~valid,
        cfg.gae_lambda,
    )
    keep = valid.reshape(-1)
    flat = {k: v.reshape(-1, *v.shape[2:])[keep] for k, v in data.items()}
    adv, target = adv.reshape(-1)[keep], target.reshape(-1)[keep]
    n = int(keep.sum())
    run.rollout.clear()
    if n == 0:
        return {}
    action = flat["action"]
    if run.box:  # the composite action (choice, z) of deepqsq.ppo.gaussian
        action = torch.cat([action.to(flat["env_action"].dtype).unsqueeze(-1), flat["env_action"]], dim=-1)
    td = TensorDict(
        {
            "observation": flat["obs"],
            "offset": flat["offset"],
            "mask": flat["mask"],
            "action": action,
            "action_log_prob": flat["log_prob"],
            "advantage": adv.unsqueeze(-1),
            "value_target": target.unsqueeze(-1),
        },
        batch_size=[n],
    )
    params = run.params
    sums: dict[str, float] = {}
    count = 0
    mb = int(cfg.minibatch_size)
    for _ in range(int(cfg.epochs)):
        perm = torch.as_tensor(run.rng.permutation(n), device=dev)
        for start in range(0, n, mb):
            idx = perm[start : start + mb]
            out = run.loss(td[idx])
            total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
            run.opt.zero_grad(set_to_none=True)
            total.backward()
            if cfg.max_grad_norm > 0:
                torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
            run.opt.step()
            for key in ("loss_objective", "loss_critic", "loss_entropy", "clip_fraction", "kl_approx"):
                sums[key] = sums.get(key, 0.0) + float(out[key].detach())
            count += 1
            if run.safety is not None:
                run.safety.update(_safety_batch(flat, idx))
    run.updates += 1
    return {k: v / count for k, v in sums.items()}


def _safety_batch(flat: dict[str, torch.Tensor], idx: torch.Tensor) -> SimpleNamespace:
    """The fields :meth:`~deepqsq.deep.safety.LearnedSafety.update` reads."""
    return SimpleNamespace(
        obs=flat["obs"][idx],
        next_obs=flat["next_obs"][idx],
        action=flat["action"][idx],
        env_move=flat["env_move"][idx],
        safe_next=flat["safe_next"][idx],
        disp_class=flat["disp_class"][idx],
        displacement=flat["displacement"][idx],
    )


def explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    """``1 - Var(target - pred) / Var(target)`` (NaN when the target does not vary)."""
    var = float(np.var(target))
    return float("nan") if var == 0 else 1.0 - float(np.var(target - pred)) / var
