"""PPO over the product (agent.kind: ppo), on torchrl's clipped loss and GAE.

One file per idea:

* the ``ppo`` section (:class:`~deepqsq.config.schema.PPOConfig`) checks its own ranges;
  the shared keys PPO does not read are in :data:`~deepqsq.config.schema.READ_BY`;
* :mod:`deepqsq.ppo.policy`: the policy heads (masked categorical over the
  environment's actions and the ε-actions; squashed Gaussian for a Box environment
  action beside a categorical choice among move and ε-actions) and the value network;
* :mod:`deepqsq.ppo.modules`: both heads as torchrl modules for ``ClipPPOLoss``;
* :mod:`deepqsq.ppo.rollout`: rollout storage and GAE with the product's per-step
  discount (Eq. 12);
* :mod:`deepqsq.ppo.update`: the epochs of minibatch steps on torchrl's ``ClipPPOLoss``;
* :mod:`deepqsq.ppo.run_state`: one run (environment copies, networks, storage,
  learned safety values, random stream) and its checkpoint;
* :mod:`deepqsq.ppo.runner`: :class:`~deepqsq.ppo.runner.PPORunner`, the
  :class:`~deepqsq.learners.base.Learner` the trainer drives.

Importing this package loads nothing heavy (torch comes with the submodules).
"""
