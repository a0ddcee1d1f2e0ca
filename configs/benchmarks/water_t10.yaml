# The Reward Machines benchmark's Water single task (water/t10: yellow, then cyan, then
# magenta, touching no other colour on the way) on map 1, as the benchmark runs it:
# 2,000,000 env steps per run, a new episode as soon as one ends (done, a wrong colour,
# or 600 steps), and the benchmark's metric (the last 100 episodes' reward per step over
# the best one, at 200 ticks) into normalized.csv and summary.json (normalized_reward,
# steps_to_normalized). The Water world has no model: the metric divides by the best
# reward per step any episode of the directory's runs reached (the published export
# divides by the best of its agents' episodes), benchmark.optimal: best.
# The learner: Double DQN over the product, 32 copies of the world stepped as arrays,
# counterfactual experiences over the automaton states (what CRM does with the
# machine), 3-step returns along each copy's moves (dqn.n_step), a dueling 2 x 256
# network, four minibatches of 256 per vector step (32 samples per env step, as
# published), ε from 1 to 0.01 over the first 10% of the budget (the published
# setting), the reward of 1 on completion (task.r_F: 0.01 pays 0.99; the episode ends
# there, so r_F only scales the reward). The discount on other steps is 0.95, not the
# published 0.9: at 0.9 a completion 50 steps away is worth 0.005, too little for the
# network to tell the moves that touch a wrong ball from the others (measured in
# docs/reward_machines.md). The benchmark trains on maps 1-10 with 2 runs each:
# --set env.kwargs.map=N --set train.seed=S (docs/reward_machines.md).
env:
  id: deepqsq/WaterWorld-v0
  kwargs: {map: 1}
task:
  name: water/t10
  r_F: 0.01
  gamma_F: 0.95
  on_accept: terminate
  on_violation: terminate
agent:
  kind: dqn
  counterfactual: true
explore:
  kind: egreedy
  schedule: linear
  start: 1.0
  end: 0.01
  decay_episodes: 10
dqn:
  hidden: [256, 256]
  dueling: true
  n_step: 3
  lr: 0.0002
  batch_size: 256
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 4
  target_update: soft
  tau: 0.005
  n_envs: 32
safety:
  enabled: false
train:
  runs: 1
  episodes: 100
  steps_per_episode: 625
  autoreset: true
  max_episode_steps: 600
  seed: 0
  plots: false
benchmark:
  metric: rm
  optimal: best
