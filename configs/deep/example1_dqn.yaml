# Double DQN with learned safety values on the paper's Example 1 (stochastic moves).
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: true, observation: rowcol}
task:
  formula: (FG a | FG b) & G !c
agent:
  kind: dqn
explore: {kind: egreedy, schedule: linear, start: 1.0, end: 0.05, decay_episodes: 40}
dqn: {hidden: [128, 128], n_envs: 8, learning_starts: 1000, train_freq: 1, target_update_interval: 500}
safety: {enabled: true, beta: 1.0}
train: {runs: 1, episodes: 100, steps_per_episode: 200, seed: 0}
