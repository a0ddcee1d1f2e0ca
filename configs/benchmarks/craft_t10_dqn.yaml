# The Reward Machines benchmark's Craft single task (craft/t10) on map 1 with our deep
# learner instead of the table (configs/benchmarks/craft_t10.yaml): 2,000,000 env
# steps per run, a new episode as soon as one ends (done, or 1,000 steps), the
# benchmark's metric divided by our exact optimum of the map (equal to the published
# constant). Double DQN over the product on the cell's (row, column), 32 copies of the
# world, counterfactual experiences over the automaton states, and planning: value
# iteration on the learned transition network (which needs safety.enabled; beta 0
# keeps the safety values out of the score: the Craft world has nothing unsafe).
# --set agent.planning_sweeps=0 --set safety.enabled=false gives the network alone.
env:
  id: deepqsq/CraftWorld-v0
  kwargs: {map: 1, observation: rowcol}
task:
  name: craft/t10
  r_F: 0.01
  gamma_F: 0.9
  on_accept: terminate
agent:
  kind: dqn
  counterfactual: true
  planning_sweeps: 30
explore:
  kind: egreedy
  schedule: linear
  start: 1.0
  end: 0.01
  decay_episodes: 10
dqn:
  hidden: [256, 256]
  lr: 0.0002
  batch_size: 256
  buffer_size: 200000
  learning_starts: 1000
  train_freq: 1
  target_update: soft
  tau: 0.005
  n_envs: 32
safety:
  enabled: true
  beta: 0.0
train:
  runs: 1
  episodes: 100
  steps_per_episode: 625
  autoreset: true
  max_episode_steps: 1000
  seed: 0
  plots: false
benchmark:
  metric: rm
  optimal: exact
