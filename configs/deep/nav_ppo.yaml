# PPO without safety values on the continuous navigation world of nav_dqn.yaml
# (8 headings, random starts), task GF goal1 & GF goal2 & G !unsafe with r_F = 0.9 and
# gamma_F = 0.99; evaluated by Monte Carlo rollouts of the greedy policy.
# One policy and one value network per E-LDGBA state (ppo.state_heads), training
# starts in a random E-LDGBA state (ppo.automaton_starts) and a value network that
# starts near 0 (ppo.value_gain): without the first two PPO never completes a round
# (it learns the nearer goal; a random walk from one goal reaches the other before an
# unsafe region in 0.06% of 200-step tries), without the third a stage's policy can
# turn deterministic before it finds a reward (seed 1: 0.000). A violation ends the
# episode (its sink pays nothing, so values do not change) and the copy restarts at
# once (train.autoreset). 16 envs x 200 steps x 200 episodes = 640,000 env steps.
# P(round before violation), greedy / sampled, seeds 0-2: 0.63 / 0.73, 0.45 / 0.65,
# 0.77 / 0.77 (docs/ppo.md, "Measured results").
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
ppo: {n_envs: 16, rollout_steps: 128, epochs: 4, minibatch_size: 256, lr: 0.001, entropy_coef: 0.01, hidden: [64, 64], state_heads: true, automaton_starts: 1.0, value_gain: 0.01}
safety: {enabled: false}
train: {runs: 1, episodes: 200, steps_per_episode: 200, seed: 0, autoreset: true}
