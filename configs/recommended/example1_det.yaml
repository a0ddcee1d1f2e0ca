# Example 1, deterministic moves: the settings we recommend (docs/reproduction.md,
# "Recommended settings"). The paper's budget and task (5 runs x 10,000 episodes x 200
# steps, r_F 0.99, gamma_F 0.99999, the run continues after a violation); changed from
# configs/paper/example1_det_safe.yaml:
#   agent.planning_sweeps: 2  -- two sweeps of value iteration on the learned (MLE)
#       model before each episode. With alpha = 1/Count the values creep towards Pmax
#       as n^-(1 - r_F) and stay near 0.1-0.3 (value error 0.87); planned values match
#       Pmax (value error 0.000), and the policy they rank is optimal in every run.
#   safety.shield: 0.5  -- a move whose estimated chance of a safe next state is below
#       0.5 is not selected, by the greedy or by the random branch of ε-greedy. Eq. 25
#       keeps picking such moves at random with probability ε; on a deterministic grid
#       one try tells they are unsafe. Unsafe visits 12.8 -> 6.6 per run (plain
#       Q-learning at the paper's settings: 113.8).
# Kept from the paper: ε = 1/episode (more exploration only adds unsafe visits here),
# safety values with beta = 1, alpha = 1/Count (the planned values replace it).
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
  epsilon_actions: learned
  planning_sweeps: 2
explore:
  kind: egreedy
  schedule: inverse
  start: 1.0
safety:
  enabled: true
  beta: 1.0
  mode: one_step
  update: global
  shield: 0.5
train:
  runs: 5
  episodes: 10000
  steps_per_episode: 200
  seed: 0
