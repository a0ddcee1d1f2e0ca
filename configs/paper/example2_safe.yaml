# The paper's Example 2 (Fig. 12), the 10 x 10 slippery grid (15% uniform slips):
# safe Q-learning with safety values. Budget of the paper: 10 runs x 1,000 episodes x 4,000 steps.
# Pmax = 0 here (docs/paper.md R10): the summary reports horizon-bounded metrics instead.
env:
  id: deepqsq/SlipperyGrid-v0
  kwargs: {p: 0.15}
task:
  formula: GF(goal1 & F goal2) & G !unsafe   # Eq. 32 as docs/paper.md R5 reads it
  r_F: 0.99
  gamma_F: 0.99999
  shaping: false
  on_violation: continue
agent:
  kind: tabular
  learning_rate: count
  epsilon_actions: learned
explore:
  kind: egreedy
  schedule: inverse
  start: 1.0
safety:
  enabled: true
  beta: 1.0
  mode: one_step
  update: global
train:
  runs: 10
  episodes: 1000
  steps_per_episode: 4000
  seed: 0
