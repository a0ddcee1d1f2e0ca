description: >-
  Deep exploration on the 100 x 100 slippery grid (configs/deep/grid100_dqn.yaml:
  GF goal1 & GF goal2 & G !unsafe, sideways slips p = 0.85, random starts), 2,969,600
  env steps per run (64 envs), Double DQN with counterfactual replay and learned safety
  values (beta = 1), ε-greedy 1 -> 0.05 over 25 episodes in every variant. The baseline
  is the network alone with the paper's form of the learned safety values; planning
  adds value iteration on the learned transition network, and the observed safety
  statuses of the cells entered (safety.observed) that keep Q_s from drifting. Other layouts: --set env.kwargs.seed=1 (or 2).
base: ../deep/grid100_dqn.yaml
runs: 3
set: [train.plots=false]
variants:
  - name: DQN, egreedy + safety values
    set: [agent.planning_sweeps=0, safety.observed=false]
  - name: DQN + planning
    set: []
