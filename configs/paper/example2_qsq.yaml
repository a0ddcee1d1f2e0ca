# The paper's Example 2 (Fig. 12), 10 x 10 slippery grid: QSQ-learning (Table 1,
# second row), i.e. safety values and quantum action selection.
# Budget of the paper: 10 runs x 1,000 episodes x 4,000 steps. Pmax = 0 here (docs/paper.md R10).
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
  kind: quantum                     # Algorithm 2: Grover search with gate and readout noise
  schedule: linear                  # noise p from 0.1 down to 0.01 over training
  start: 0.1
  end: 0.01
quantum:
  method: exact                     # sample the exact outcome tables (same law as the circuit)
  p_meas: null                      # readout noise = gate noise = p (the paper)
  resolution: 0.005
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
