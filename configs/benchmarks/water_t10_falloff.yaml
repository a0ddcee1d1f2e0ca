# The Reward Machines benchmark's Water single task as the published code pays it
# (water/t10-falloff: yellow, then cyan, touching no other colour on the way, then any
# colour; the reading we take the published curves to be learned on, see
# docs/reward_machines.md), with the setting measured best on it: the learner of
# water_t10.yaml (Double DQN over the product, 32 copies, counterfactual experiences,
# 3-step returns, dueling 2 x 256, four minibatches of 256 per vector step, discount
# 0.95) plus
# - episodic return bounds on the targets and the 16 best episodes kept outside the
#   replay buffer (a quarter of every minibatch), so a short route found once stays
#   learned (dqn.return_bound, dqn.elite_episodes);
# - ε from 1 to 0.001 over the first 200,000 env steps (10 of 24 blocks): late
#   failures are the greedy policy's, and less noise lets a run follow its route;
# - the learning rate held at 2e-4 for 300,000 env steps, then down to 2e-5 over the
#   next 150,000 (dqn.lr_decay_start, dqn.lr_decay_steps, dqn.lr_end): the route is
#   found at the full rate, and the policy flips less on map 2's close approach.
# With an ensemble of three Q-networks (--set dqn.ensemble=3) the median first reaches
# 0.95 at 430,000 env steps (six or nine runs) against 360,000 (nine runs; 440,000 with
# six), holds it less steadily, and takes 2.1-2.7 times the wall time.
# 480,000 env steps per run (24 blocks of 20,000); the metric (the last 100 episodes'
# reward per step over the best one) into normalized.csv and summary.json. The
# benchmark's runs: --set env.kwargs.map=N --set train.seed=S, maps 1-3 x seeds 0-2
# (configs/benchmarks/water_falloff_compare.yaml; the report divides by the shortest
# episode of each map, python scripts/rm_benchmark.py --shortest 1:38,2:36,3:26 for the
# bests of docs/reward_machines.md).
env:
  id: deepqsq/WaterWorld-v0
  kwargs: {map: 1}
task:
  name: water/t10-falloff
  r_F: 0.01
  gamma_F: 0.95
  on_accept: terminate
  on_violation: terminate
agent:
  kind: dqn
  counterfactual: true
explore:
  kind: egreedy
  schedule: linear
  start: 1.0
  end: 0.001
  decay_episodes: 10
dqn:
  hidden: [256, 256]
  dueling: true
  n_step: 3
  lr: 0.0002
  lr_decay_start: 300000
  lr_decay_steps: 150000
  lr_end: 0.00002
  batch_size: 256
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  gradient_steps: 4
  target_update: soft
  tau: 0.005
  n_envs: 32
  return_bound: true
  elite_episodes: 16
safety:
  enabled: false
train:
  runs: 1
  episodes: 24
  steps_per_episode: 625
  autoreset: true
  max_episode_steps: 600
  seed: 0
  plots: false
benchmark:
  metric: rm
  optimal: best
