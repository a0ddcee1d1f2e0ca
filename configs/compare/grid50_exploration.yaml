description: >-
  Exploration strategies of the tabular learner on the 50 x 50 slippery grid
  (GF goal1 & GF goal2 & G !unsafe, sideways slips p = 0.85, random starts), 800,000
  env steps per run, ε-greedy (1 -> 0.05 over 400 episodes) with count-based safety
  values (beta = 1) in every variant. Other layouts: --set env.kwargs.seed=1 (or 2).
base: ../deep/grid20_dqn.yaml
runs: 3
set: [agent.kind=tabular, agent.learning_rate=constant, agent.alpha=0.1, agent.counterfactual=false,
      env.kwargs.size=50, train.steps_per_episode=800, train.episodes=1000, explore.decay_episodes=400,
      train.plots=false, train.eval_every=50]
variants:
  - name: egreedy + safety values
    set: []
  - name: counterfactual
    set: [agent.counterfactual=true]
  - name: counterfactual + count bonus
    set: [agent.counterfactual=true, bonus.kind=count, bonus.scale=0.01]
  - name: counterfactual + optimistic Q
    set: [agent.counterfactual=true, agent.q_init=1.0]
  - name: count bonus
    set: [bonus.kind=count, bonus.scale=0.01]
  - name: planning
    set: [agent.planning_sweeps=2]
  - name: planning + optimistic Q (R-max)
    set: [agent.planning_sweeps=2, agent.q_init=1.0]
