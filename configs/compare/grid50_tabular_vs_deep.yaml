description: >-
  Tabular against deep on the 50 x 50 slippery grid (the grid20 task and settings on a
  seeded 50 x 50 layout), equal env steps (800,000 per run), 800-step episodes.
base: ../deep/grid20_dqn.yaml
runs: 3
set: [env.kwargs.size=50, train.steps_per_episode=800, dqn.buffer_size=300000, train.plots=false]
variants:
  - name: tabular
    set: [agent.kind=tabular, agent.learning_rate=constant, agent.alpha=0.1, agent.counterfactual=false,
          train.episodes=1000, explore.decay_episodes=400, train.eval_every=100]
  - name: tabular, counterfactual
    set: [agent.kind=tabular, agent.learning_rate=constant, agent.alpha=0.1, agent.counterfactual=true,
          train.episodes=1000, explore.decay_episodes=400, train.eval_every=100]
  - name: DQN
    set: [train.episodes=62, explore.decay_episodes=25, train.eval_every=8]
