description: >-
  Tabular against deep on the 20 x 20 slippery grid (configs/deep/grid20_dqn.yaml: two
  accepting sets and a safety part), equal env steps (300,800 per run), exact
  satisfaction and expected rounds within 400 steps against env steps (eval_every).
  Tabular: Algorithm 1 with count-based safety values, constant alpha 0.1, one env;
  with and without counterfactual updates over automaton states (agent.counterfactual).
base: ../deep/grid20_dqn.yaml
runs: 3
set: [train.eval_every=5]
variants:
  - name: tabular
    set: [agent.kind=tabular, agent.learning_rate=constant, agent.alpha=0.1, agent.counterfactual=false,
          train.episodes=752, explore.decay_episodes=320, train.eval_every=80]
  - name: tabular, counterfactual
    set: [agent.kind=tabular, agent.learning_rate=constant, agent.alpha=0.1, agent.counterfactual=true,
          train.episodes=752, explore.decay_episodes=320, train.eval_every=80]
  - name: DQN
    set: []
