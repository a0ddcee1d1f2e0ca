# Double DQN with learned safety values and counterfactual replay on a 20 x 20
# slippery grid (sideways slips: 0.85 intended, 0.075 to each side), a task with two
# accepting sets and a safety part. Budget: 16 envs x 400 steps x 47 episodes =
# 300,800 env steps. r_F = 0.9 and gamma_F = 0.99 (not the paper's 0.99 / 0.99999):
# with gamma_F near 1 the values carry no preference for reaching the goals soon and
# the network's greedy policy wanders (docs/deep.md, "Choosing the settings").
env:
  id: deepqsq/LargeSlipperyGrid-v0
  kwargs: {size: 20, seed: 0, dynamics: sideways, p: 0.85, random_start: true, observation: rowcol}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
  on_violation: continue
agent:
  kind: dqn
  counterfactual: true
explore:
  kind: egreedy
  schedule: linear
  start: 1.0
  end: 0.05
  decay_episodes: 20
dqn:
  hidden: [256, 256]
  lr: 0.00025
  batch_size: 128
  buffer_size: 100000
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  target_update: soft
  tau: 0.005
  target_update_interval: 500
  n_envs: 16
  device: cpu
safety:
  enabled: true
  beta: 1.0
train:
  runs: 1
  episodes: 47
  steps_per_episode: 400
  seed: 0
