description: >-
  Exploration rules on the paper's Example 1 (stochastic moves) with safety values:
  epsilon-greedy (Eq. 25, epsilon = 1/episode), Boltzmann (temperature 0.1 down to 0.001, exponential) and
  the quantum selector (Algorithm 2, noise 0.1 down to 0.01), 5 runs x 10,000 episodes.
base: ../paper/example1_stoch_safe.yaml
runs: 5
set: [train.eval_every=1000]
variants:
  - name: epsilon-greedy
    set: []
  - name: Boltzmann
    set: [explore.kind=boltzmann, explore.schedule=exponential, explore.start=0.1, explore.end=0.001]
  - name: quantum
    set: [explore.kind=quantum, explore.schedule=linear, explore.start=0.1, explore.end=0.01]
