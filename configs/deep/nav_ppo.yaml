# PPO without safety values on the continuous navigation world of nav_dqn.yaml
# (8 headings, random starts), task GF goal1 & GF goal2 & G !unsafe with r_F = 0.9 and
# gamma_F = 0.99; evaluated by Monte Carlo rollouts of the greedy policy.
# One policy and one value network per E-LDGBA state (ppo.state_heads) and training
# starts in a random E-LDGBA state (ppo.automaton_starts): without them PPO never
# completes a round (it learns the nearer goal; a random walk from one goal reaches
# the other before an unsafe region in 0.06% of 200-step tries). A violation ends the
# episode (its sink pays nothing, so values do not change) and the copy restarts at
# once (train.autoreset). 16 envs x 200 steps x 200 episodes = 640,000 env steps;
# P(round before violation) and wall times of seeds 0-2: docs/ppo.md, "Measured results".
env:
  id: deepqsq/ContinuousNav-v0
  kwargs: {headings: 8, step: 0.04, sigma: 0.01, start: null}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
  on_violation: terminate
agent:
  kind: ppo
ppo: {n_envs: 16, rollout_steps: 128, epochs: 4, minibatch_size: 256, lr: 0.001, entropy_coef: 0.01, hidden: [64, 64], state_heads: true, automaton_starts: 1.0}
safety: {enabled: false}
train: {runs: 1, episodes: 200, steps_per_episode: 200, seed: 0, autoreset: true}
