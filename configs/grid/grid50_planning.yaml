# Tabular learning with planning on the learned model on the 50 x 50 slippery grid
# (sideways slips: 0.85 intended, 0.075 to each side; random starts), the task with two
# accepting sets and a safety part. Budget: 1,000 episodes x 800 steps = 800,000 env
# steps. Before each episode two sweeps of value iteration over the product on the
# transition counts (agent.planning_sweeps; docs/exploration.md); ε-greedy and
# count-based safety values as in Algorithm 1. Other layouts: --set env.kwargs.seed=1.
env:
  id: deepqsq/LargeSlipperyGrid-v0
  kwargs: {size: 50, seed: 0, dynamics: sideways, p: 0.85, random_start: true}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
agent:
  kind: tabular
  learning_rate: constant
  alpha: 0.1
  planning_sweeps: 2
explore: {kind: egreedy, schedule: linear, start: 1.0, end: 0.05, decay_episodes: 400}
safety: {enabled: true, beta: 1.0}
train: {runs: 3, episodes: 1000, steps_per_episode: 800, seed: 0, eval_every: 50}
