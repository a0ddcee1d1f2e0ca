# Double DQN without safety values on the continuous navigation world, 8 headings
env:
  id: deepqsq/ContinuousNav-v0
  kwargs: {headings: 8, step: 0.04, sigma: 0.01}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
agent:
  kind: dqn
explore: {kind: egreedy, schedule: linear, start: 1.0, end: 0.05, decay_episodes: 50}
dqn: {hidden: [256, 256], n_envs: 16, learning_starts: 2000, train_freq: 1, target_update_interval: 500}
safety: {enabled: false}
train: {runs: 1, episodes: 100, steps_per_episode: 200, seed: 0}
