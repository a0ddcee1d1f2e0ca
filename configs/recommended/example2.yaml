# Example 2 (the 10 x 10 slippery grid, 15% uniform slips, Table 1): the settings we
# recommend (docs/reproduction.md, "Recommended settings"). The paper's budget and task
# (10 runs x 1,000 episodes x 4,000 steps); changed from configs/paper/example2_safe.yaml:
#   agent.planning_sweeps: 2  -- value iteration on the learned (MLE) model before each
#       episode: the greedy policies stay safe for 4,000 steps with probability
#       0.987-0.992 (the best policy: 0.992; Q-learning at the paper's settings:
#       0.029-0.985) and complete 543-553 rounds of the best 553.
#   safety.shield: 0.5  -- moves whose estimated chance of a safe next state is below
#       0.5 are not selected, by the greedy or by the random branch.
# Unsafe visits 199 per run against 51,434 for Q-learning at the paper's settings
# (259x fewer; the paper's QSQ row: 962-2,294). ε stays 1/episode.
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
  runs: 10
  episodes: 1000
  steps_per_episode: 4000
  seed: 0
