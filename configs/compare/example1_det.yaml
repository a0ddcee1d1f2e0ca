description: >-
  The paper's Example 1 (Fig. 6), deterministic moves, at the paper's budget (5 runs x
  10,000 episodes x 200 steps): Q-learning, safe Q-learning with safety values
  (Algorithm 1) and QSQ-learning (safety values and quantum action selection).
base: ../paper/example1_det_safe.yaml
runs: 5
set: [train.eval_every=1000]
variants:
  - name: Q-learning
    set: [safety.enabled=false]
  - name: safety values
    set: []
  - name: QSQ-learning
    set: [explore.kind=quantum, explore.schedule=linear, explore.start=0.1, explore.end=0.01, safety.enabled=true]
