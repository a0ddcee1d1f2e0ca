# PPO without safety values on the continuous navigation world of nav_dqn.yaml
# (8 headings, random starts), task GF goal1 & GF goal2 & G !unsafe with r_F = 0.9 and
# gamma_F = 0.99; evaluated by Monte Carlo rollouts of the greedy policy. It does not
# learn the task: P(round before violation) 0.000 at seed 0 (docs/ppo.md, "Measured results").
env:
  id: deepqsq/ContinuousNav-v0
  kwargs: {headings: 8, step: 0.04, sigma: 0.01, start: null}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
agent:
  kind: ppo
ppo: {n_envs: 16, rollout_steps: 128, epochs: 4, minibatch_size: 256, lr: 0.001, entropy_coef: 0.01, hidden: [64, 64]}
safety: {enabled: false}
train: {runs: 1, episodes: 150, steps_per_episode: 200, seed: 0}
