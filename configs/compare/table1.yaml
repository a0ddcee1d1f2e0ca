description: >-
  The paper's Table 1: Example 2 (Fig. 12, the 10 x 10 slippery grid, Pmax = 0) at the
  paper's budget (10 runs x 1,000 episodes x 4,000 steps), Q-learning without safety
  values against QSQ-learning. Horizon metrics with H = 4,000 stand in for satisfaction.
base: ../paper/example2_q.yaml
runs: 10
set: [train.eval_every=100]
variants:
  - name: Q-learning
    set: []
  - name: QSQ-learning
    set: [explore.kind=quantum, explore.schedule=linear, explore.start=0.1, explore.end=0.01, safety.enabled=true]
