description: >-
  The Water single task as the published code pays it (water/t10-falloff: yellow, then
  cyan, touching nothing else, then any colour), the task we take the published
  curves to be learned on: the same learner as water_compare.yaml (configs/benchmarks/water_t10.yaml),
  480,000 env steps per run (24 blocks of 20,000), 2 runs per map, maps 1-3. About 7.5
  minutes per run on one CPU core. python scripts/rm_benchmark.py --compare DIR --suite
  water-single divides every curve by the best episode of its map over these runs; keep
  it apart from water_compare.yaml's runs, whose task is harder (its best episodes are
  longer).
base: water_t10.yaml
runs: 2
set: [task.name=water/t10-falloff, train.episodes=24]
variants:
  - name: DQN on the published reading / M1
    set: [env.kwargs.map=1]
  - name: DQN on the published reading / M2
    set: [env.kwargs.map=2]
  - name: DQN on the published reading / M3
    set: [env.kwargs.map=3]
