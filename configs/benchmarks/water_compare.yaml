description: >-
  The Reward Machines benchmark's Water single task (water/t10), 2,000,000 env steps per
  run, 2 runs per map as published, maps 1-3 here (the published runs use maps 1-10:
  add variants): Double DQN with counterfactual experiences, 3-step returns and a
  dueling network (configs/benchmarks/water_t10.yaml). About 55 minutes per run on one
  CPU core. Variants are named "<learner> / M<map>"; python scripts/rm_benchmark.py
  --compare DIR --suite water-single divides every curve by the best episode of its map
  over all runs (--budget N cuts the runs at N env steps).
base: water_t10.yaml
runs: 2
set: []
variants:
  - name: DQN + counterfactual + 3-step / M1
    set: [env.kwargs.map=1]
  - name: DQN + counterfactual + 3-step / M2
    set: [env.kwargs.map=2]
  - name: DQN + counterfactual + 3-step / M3
    set: [env.kwargs.map=3]
