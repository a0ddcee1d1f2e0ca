# Double DQN with planning on its learned transition network, on the 50 x 50 slippery
# grid (sideways slips: 0.85 intended, 0.075 to each side; random starts), the task
# with two accepting sets and a safety part. Budget: 16 envs x 800 steps x 62 episodes
# = 793,600 env steps. Before each episode 30 sweeps of value iteration over the
# product on the transition network the learned safety values train
# (agent.planning_sweeps, warm-started); the run acts by the planned values on the
# cells it has entered and every update also fits the network to them
# (docs/exploration.md, "Deep planning"). Without planning the same settings reach
# 0.1-34% of the best expected rounds on layout 0 (docs/results.md). One update every
# 2 vector steps (dqn.train_freq: 2) keeps the run under 10 minutes on 2 cores (about
# 5.5); the plan, not the update count, is what finds the task. Other layouts:
# --set env.kwargs.seed=1 (or 2).
env:
  id: deepqsq/LargeSlipperyGrid-v0
  kwargs: {size: 50, seed: 0, dynamics: sideways, p: 0.85, random_start: true, observation: rowcol}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
  on_violation: continue
agent:
  kind: dqn
  counterfactual: true
  planning_sweeps: 30
explore:
  kind: egreedy
  schedule: linear
  start: 1.0
  end: 0.05
  decay_episodes: 25
dqn:
  hidden: [256, 256]
  lr: 0.00025
  batch_size: 128
  buffer_size: 300000
  learning_starts: 2000
  train_freq: 2
  gradient_steps: 1
  target_update: soft
  tau: 0.005
  n_envs: 16
  device: cpu
safety:
  enabled: true
  beta: 1.0
train:
  runs: 1
  episodes: 62
  steps_per_episode: 800
  seed: 0
  eval_every: 4
