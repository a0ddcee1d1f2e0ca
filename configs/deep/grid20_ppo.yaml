# PPO with learned safety values on the policy (docs/ppo.md) on the 20 x 20 slippery
# grid of grid20_dqn.yaml (sideways slips: 0.85 intended, 0.075 to each side), task
# GF goal1 & GF goal2 & G !unsafe with r_F = 0.9 and gamma_F = 0.99. Budget: 16 envs x
# 400 steps x 60 episodes = 384,000 env steps.
env:
  id: deepqsq/LargeSlipperyGrid-v0
  kwargs: {size: 20, seed: 0, dynamics: sideways, p: 0.85, random_start: true, observation: rowcol}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
  on_violation: continue
agent:
  kind: ppo
ppo:
  n_envs: 16
  rollout_steps: 128
  epochs: 4
  minibatch_size: 256
  lr: 0.001
  clip: 0.2
  gae_lambda: 0.95
  entropy_coef: 0.01
  value_coef: 0.5
  max_grad_norm: 0.5
  hidden: [64, 64]
  device: cpu
safety:
  enabled: true
  beta: 1.0
train:
  runs: 1
  episodes: 60
  steps_per_episode: 400
  seed: 0
