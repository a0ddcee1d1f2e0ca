description: >-
  The Water single task as the published code pays it (water/t10-falloff: yellow, then
  cyan, touching nothing else, then any colour), the task we take the published curves
  to be learned on, 480,000 env steps per run (24 blocks of 20,000), 3 runs per map
  (seeds 0-2), maps 1-3, two learners: the learner of water_t10.yaml on that task ("DQN on the
  published reading", about 7.5 minutes per run on one CPU core) and the setting of
  configs/benchmarks/water_t10_falloff.yaml, set here key by key ("recommended": return
  bounds, elite episodes, ε to 0.001, late learning-rate decay; about 7 minutes per
  run). python scripts/rm_benchmark.py --compare DIR --suite
  water-single --tick-steps 10000 divides every curve by the best episode of its map
  over these runs and reads them on the published grid (add --shortest 1:38,2:36,3:26
  to divide by the bests of docs/reward_machines.md); keep it apart from
  water_compare.yaml's runs, whose task is harder (its best episodes are longer).
base: water_t10.yaml
runs: 3
set: [task.name=water/t10-falloff, train.episodes=24]
variants:
  - name: DQN on the published reading / M1
    set: [env.kwargs.map=1]
  - name: DQN on the published reading / M2
    set: [env.kwargs.map=2]
  - name: DQN on the published reading / M3
    set: [env.kwargs.map=3]
  - name: recommended / M1
    set: [env.kwargs.map=1, dqn.return_bound=true, dqn.elite_episodes=16, explore.end=0.001,
      dqn.lr_decay_start=300000, dqn.lr_decay_steps=150000, dqn.lr_end=0.00002]
  - name: recommended / M2
    set: [env.kwargs.map=2, dqn.return_bound=true, dqn.elite_episodes=16, explore.end=0.001,
      dqn.lr_decay_start=300000, dqn.lr_decay_steps=150000, dqn.lr_end=0.00002]
  - name: recommended / M3
    set: [env.kwargs.map=3, dqn.return_bound=true, dqn.elite_episodes=16, explore.end=0.001,
      dqn.lr_decay_start=300000, dqn.lr_decay_steps=150000, dqn.lr_end=0.00002]
