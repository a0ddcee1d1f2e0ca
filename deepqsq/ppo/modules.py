"""The policy and value networks as torchrl modules, for ``ClipPPOLoss``: the
categorical head (:mod:`deepqsq.ppo.policy`) or the squashed Gaussian beside the
move/ε choice (:mod:`deepqsq.ppo.gaussian`).
"""

from __future__ import annotations

from torch import nn

from deepqsq.ppo.gaussian import MoveOrEpsilon


def torchrl_modules(policy: nn.Module, critic: nn.Module, box: bool = False):
    """The policy as a torchrl ``ProbabilisticActor`` and the value network as a
    ``ValueOperator`` (input keys ``observation``, ``offset``, ``mask``; the action
    under ``action`` and its log-probability under ``action_log_prob``).

    Args:
        policy: :class:`CategoricalPolicy` or, with ``box``,
            :class:`~deepqsq.ppo.gaussian.SquashedGaussianPolicy`.
        critic: The value network.
        box: A Box environment action (the composite distribution of
            :mod:`deepqsq.ppo.gaussian`).

    """
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MaskedCategorical, ProbabilisticActor, ValueOperator

    if box:
        module = TensorDictModule(policy, in_keys=["observation", "offset"], out_keys=["logits", "loc", "scale"])
        actor = ProbabilisticActor(
            module,
            in_keys=["logits", "mask", "loc", "scale"],
            distribution_class=MoveOrEpsilon,
            return_log_prob=True,
        )
    else:
        module = TensorDictModule(policy, in_keys=["observation", "offset"], out_keys=["logits"])
        actor = ProbabilisticActor(
            module, in_keys=["logits", "mask"], distribution_class=MaskedCategorical, return_log_prob=True
        )
    return actor, ValueOperator(critic, in_keys=["observation"])
