# The Reward Machines benchmark's Office single task (office/t3: coffee and the mail in
# either order, then the office, never a plant), as the benchmark runs it: 100,000 env
# steps per run, a new episode as soon as one ends (done, a plant, or 1,000 steps), and
# the benchmark's metric (the last 100 episodes' reward per step over the optimal one,
# at 100 ticks) into normalized.csv and summary.json (normalized_reward,
# steps_to_normalized). The learner: tabular Q-learning over the product with the
# benchmark's discount 0.9 and learning rate 0.5, ε = 0.1, optimistic initial values
# (the benchmark's q_init 2 on rewards of 1 is 0.2 here, rewards being 1 - r_F = 0.1),
# counterfactual updates over the automaton states (what CRM does with the machine)
# and planning on the learned model. docs/reward_machines.md; other seeds:
# --set train.seed=N, more runs: --set train.runs=N.
env:
  id: deepqsq/OfficeWorld-v0
task:
  name: office/t3
  r_F: 0.9
  gamma_F: 0.9
  on_accept: terminate
  on_violation: terminate
agent:
  kind: tabular
  learning_rate: constant
  alpha: 0.5
  q_init: 0.2
  counterfactual: true
  planning_sweeps: 5
explore:
  kind: egreedy
  schedule: constant
  start: 0.1
safety:
  enabled: false
train:
  runs: 10
  episodes: 100
  steps_per_episode: 1000
  autoreset: true
  max_episode_steps: 1000
  seed: 0
  plots: false
benchmark:
  metric: rm
  optimal: exact
