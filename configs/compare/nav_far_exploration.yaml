description: >-
  Novelty on the continuous world with the goals farther apart
  (configs/deep/nav_far_dqn.yaml: steps of 0.02, goals of radius 0.05 in the corners,
  about 60 steps apart), 768,000 env steps per run, Double DQN with counterfactual
  replay and learned safety values (beta = 1), ε-greedy 1 -> 0.05 over 60 episodes in
  both variants; the second adds random network distillation (bonus.kind: rnd,
  scale 0.01, gamma_int 0.9). Monte Carlo evaluation (no exact model).
base: ../deep/nav_far_dqn.yaml
runs: 2
set: [train.plots=false]
variants:
  - name: DQN, egreedy + safety values
    set: []
  - name: DQN + RND
    set: [bonus.kind=rnd]
