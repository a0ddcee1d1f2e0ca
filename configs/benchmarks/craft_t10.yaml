# The Reward Machines benchmark's Craft single task (craft/t10: a then c, with f at
# any point of that, then b, then h) on map 1, as the benchmark runs it: 2,000,000 env
# steps per run, a new episode as soon as one ends (done, or 1,000 steps), and the
# benchmark's metric (the last 100 episodes' reward per step over the optimal one, at
# 200 ticks) into normalized.csv and summary.json (normalized_reward,
# steps_to_normalized). The learner: tabular Q-learning over the product with the
# benchmark's discount 0.9 and learning rate 0.5, ε = 0.1, optimistic initial values
# (0.2 here for the benchmark's 2 on rewards of 1), counterfactual updates over the
# automaton states and planning on the learned model. The benchmark trains on maps
# 1-10 with 6 runs each: --set env.kwargs.map=N (our exact optimum is computed for the
# map; the published constants agree with it, docs/reward_machines.md).
env:
  id: deepqsq/CraftWorld-v0
  kwargs: {map: 1}
task:
  name: craft/t10
  r_F: 0.9
  gamma_F: 0.9
  on_accept: terminate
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
  runs: 6
  episodes: 200
  steps_per_episode: 10000
  autoreset: true
  max_episode_steps: 1000
  seed: 0
  plots: false
benchmark:
  metric: rm
  optimal: exact
