# The paper's Example 1 (Fig. 6), stochastic moves: QSQ-learning, i.e. safety values and
# quantum action selection. Budget of the paper: 5 runs x 10,000 episodes x 200 steps.
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: true}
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
  mode: one_step                    # Q_s = P(next state safe) (docs/paper.md R2)
  update: global                    # recomputed at each episode start (Algorithm 1 line 14)
train:
  runs: 5
  episodes: 10000
  steps_per_episode: 200
  seed: 0
