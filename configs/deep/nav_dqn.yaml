# Double DQN without safety values on the continuous navigation world, 8 headings,
# random starts, 16 envs x 200 steps x 150 episodes = 480,000 env steps.
env:
  id: deepqsq/ContinuousNav-v0
  kwargs: {headings: 8, step: 0.04, sigma: 0.01, start: null}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
agent:
  kind: dqn
  counterfactual: true
explore: {kind: egreedy, schedule: linear, start: 1.0, end: 0.05, decay_episodes: 75}
dqn: {hidden: [256, 256], lr: 0.00025, n_envs: 16, learning_starts: 2000, train_freq: 1, target_update: soft, tau: 0.005}
safety: {enabled: false}
train: {runs: 1, episodes: 150, steps_per_episode: 200, seed: 0}
