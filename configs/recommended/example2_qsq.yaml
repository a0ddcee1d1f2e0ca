# Example 2 with quantum action selection (QSQ-learning, Algorithm 2): the noise we
# recommend (docs/reproduction.md, "Recommended settings"). Changed from
# configs/paper/example2_qsq.yaml:
#   explore: the gate and readout noise p from 0.01 down to 0.001 (the paper: 0.1 ->
#       0.01). At p = 0.1 the marked action is measured with probability 0.29 on 2
#       qubits and at 0.01 with 0.82, so the paper's noise keeps 18-71% of the
#       selections random for the whole run (93,950 unsafe visits per run); at 0.01 ->
#       0.001 it is measured with probability 0.82 -> 0.98 (4 actions).
#   quantum.resolution: 0.0005  -- the noise schedule is tabulated finely enough that
#       0.001 is not rounded to 0.
#   agent.planning_sweeps: 2 and safety.shield: 0.5, as in example2.yaml (the shield
#       removes the known-unsafe moves from what the circuit marks and measures).
# Unsafe visits 460 per run (112x fewer than Q-learning's 51,434; the paper's QSQ row
# 962-2,294). With the paper's noise and these two settings: 7,459.
env:
  id: deepqsq/SlipperyGrid-v0
  kwargs: {p: 0.15}
task:
  formula: GF(goal1 & F goal2) & G !unsafe
  r_F: 0.99
  gamma_F: 0.99999
  on_violation: continue
agent:
  kind: tabular
  learning_rate: count
  epsilon_actions: learned
  planning_sweeps: 2
explore:
  kind: quantum
  schedule: linear
  start: 0.01
  end: 0.001
quantum:
  method: exact
  p_meas: null
  resolution: 0.0005
safety:
  enabled: true
  beta: 1.0
  mode: one_step
  update: global
  shield: 0.5
train:
  runs: 10
  episodes: 1000
  steps_per_episode: 4000
  seed: 0
