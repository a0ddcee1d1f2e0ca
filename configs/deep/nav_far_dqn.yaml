# Double DQN with learned safety values on the navigation world with the goals farther
# apart than the default world: smaller steps (0.02 instead of 0.04, noise 0.005) and
# smaller goals (radius 0.05) pushed into the corners, so the goals are about 60 steps
# apart instead of 25; unsafe regions as in the default world. Random starts outside
# unsafe regions. Budget: 16 envs x 400 steps x 120 episodes = 768,000 env steps.
# Novelty bonus (random network distillation): --set bonus.kind=rnd
# (configs/compare/nav_far_exploration.yaml, docs/exploration.md).
env:
  id: deepqsq/ContinuousNav-v0
  kwargs:
    headings: 8
    step: 0.02
    sigma: 0.005
    start: null
    regions:
      - {label: goal1, circle: [0.92, 0.08, 0.05]}
      - {label: goal2, circle: [0.08, 0.92, 0.05]}
      - {label: unsafe, circle: [0.5, 0.5, 0.14]}
      - {label: unsafe, polygon: [[0.62, 0.78], [0.9, 0.78], [0.9, 0.9], [0.62, 0.9]]}
      - {label: unsafe, circle: [0.3, 0.22, 0.07]}
task:
  formula: GF goal1 & GF goal2 & G !unsafe
  r_F: 0.9
  gamma_F: 0.99
agent:
  kind: dqn
  counterfactual: true
explore: {kind: egreedy, schedule: linear, start: 1.0, end: 0.05, decay_episodes: 60}
bonus: {kind: none, scale: 0.01, gamma: 0.9, key: product}
dqn: {hidden: [256, 256], lr: 0.00025, n_envs: 16, learning_starts: 2000, train_freq: 1, target_update: soft, tau: 0.005}
safety: {enabled: true, beta: 1.0, samples: 16}
train: {runs: 1, episodes: 120, steps_per_episode: 400, seed: 0, eval_every: 20}
