# The paper's Example 1 (Fig. 6, "safe absorbing states"), deterministic moves:
# Q-learning without safety values. Budget of the paper: 5 runs x 10,000 episodes x 200 steps.
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: false}
task:
  formula: (FG a | FG b) & G !c     # Eq. 31
  r_F: 0.99                         # the simulation section's r_F and gamma_F (docs/paper.md R6)
  gamma_F: 0.99999
  shaping: false
  on_violation: continue            # episodes go on after a violation (docs/paper.md R7)
agent:
  kind: tabular
  learning_rate: count              # alpha = 1 / Count(x, u) (Algorithm 1)
  epsilon_actions: learned          # ε-actions are learned, not forced (docs/paper.md R11)
explore:
  kind: egreedy
  schedule: inverse                 # ε = 1 / episode (Algorithm 1)
  start: 1.0
safety:
  enabled: false
  beta: 1.0
  mode: one_step                    # Q_s = P(next state safe) (docs/paper.md R2)
  update: global                    # recomputed at each episode start (Algorithm 1 line 14)
train:
  runs: 5
  episodes: 10000
  steps_per_episode: 200
  seed: 0
