# A short run of the paper's Example 1 (deterministic) with the settings we recommend
# (configs/recommended/example1_det.yaml: safety values, planning on the learned model,
# the safety shield), about five seconds (the first run after installing also compiles the
# kernels, about 20 s, and says so): 3 runs x 1,000 episodes x 200 steps.
#   deepqsq train configs/quickstart.yaml
# The paper's own settings are in configs/paper/ (docs/reproduction.md compares both).
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: false}
task:
  formula: (FG a | FG b) & G !c
  r_F: 0.99
  gamma_F: 0.99999
  on_violation: continue
agent:
  kind: tabular
  learning_rate: count
  planning_sweeps: 2
explore:
  kind: egreedy
  schedule: inverse
  start: 1.0
safety:
  enabled: true
  beta: 1.0
  shield: 0.5
train:
  runs: 3
  episodes: 1000
  steps_per_episode: 200
  seed: 0
