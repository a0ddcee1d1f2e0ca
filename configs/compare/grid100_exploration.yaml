description: >-
  Exploration strategies of the tabular learner on the 100 x 100 slippery grid
  (configs/grid/grid100_planning.yaml: GF goal1 & GF goal2 & G !unsafe, sideways slips
  p = 0.85, random starts), 3,000,000 env steps per run, ε-greedy (1 -> 0.05 over 1,500
  episodes) with count-based safety values (beta = 1) in every variant. Other layouts:
  --set env.kwargs.seed=1 (or 2).
base: ../grid/grid100_planning.yaml
runs: 3
set: [train.plots=false]
variants:
  - name: egreedy + safety values
    set: [agent.planning_sweeps=0]
  - name: counterfactual
    set: [agent.planning_sweeps=0, agent.counterfactual=true]
  - name: planning
    set: []
