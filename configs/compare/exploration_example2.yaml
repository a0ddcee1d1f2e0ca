description: >-
  Exploration rules on the paper's Example 2 (10 x 10 slippery grid) with safety values:
  epsilon-greedy (1/episode), Boltzmann (temperature 0.1 down to 0.001,
  exponential) and the quantum selector (noise 0.1 down to 0.01), 10 runs x 1,000 episodes x 4,000 steps.
base: ../paper/example2_safe.yaml
runs: 10
set: [train.eval_every=100]
variants:
  - name: epsilon-greedy
    set: []
  - name: Boltzmann
    set: [explore.kind=boltzmann, explore.schedule=exponential, explore.start=0.1, explore.end=0.001]
  - name: quantum
    set: [explore.kind=quantum, explore.schedule=linear, explore.start=0.1, explore.end=0.01]
