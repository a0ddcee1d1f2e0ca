# Example 1, stochastic moves, with safety values, and the two settings that make the
# learned values converge within the paper's budget (beyond the paper, see
# docs/reproduction.md): a constant learning rate and a linear ε decay.
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: true}
task:
  formula: (FG a | FG b) & G !c
  r_F: 0.99
  gamma_F: 0.99999
  on_violation: continue
agent:
  kind: tabular
  learning_rate: constant
  alpha: 0.1
  epsilon_actions: learned
explore:
  kind: egreedy
  schedule: linear                  # from 1.0 at episode 1 to 0.01 at the last episode
  start: 1.0
  end: 0.01
safety:
  enabled: true
  beta: 1.0
  mode: one_step
  update: global
train:
  runs: 5
  episodes: 10000
  steps_per_episode: 200
  seed: 0
