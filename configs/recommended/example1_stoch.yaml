# Example 1, stochastic moves (0.1 slip to each side): the settings we recommend
# (docs/reproduction.md, "Recommended settings"). The paper's budget and task; changed
# from configs/paper/example1_stoch_safe.yaml:
#   agent.planning_sweeps: 2  -- value iteration on the learned (MLE) model before each
#       episode: the values match Pmax within 0.04 (paper settings: 1.0) and every run
#       learns an optimal policy (paper settings: none of 50).
#   explore: ε from 0.3 down to 0.001, exponentially over the first 1,000 episodes.
#       With slips the model needs several tries of each move, more than ε = 1/episode
#       gives (with it, 4 runs in 5 settle on a 0.69-0.93 policy); starting at 0.3
#       instead of 1 and decaying fast keeps the unsafe visits of exploring low.
#   safety.shield: 0.5  -- moves whose estimated chance of a safe next state is below
#       0.5 (straight into c: 0.2) are never selected; moves next to c (0.9 safe) stay.
# Unsafe visits 511 per run against 7,248 for Q-learning at the paper's settings (-93%).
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
  learning_rate: count
  epsilon_actions: learned
  planning_sweeps: 2
explore:
  kind: egreedy
  schedule: exponential
  start: 0.3
  end: 0.001
  decay_episodes: 1000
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
