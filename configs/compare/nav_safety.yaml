description: >-
  The continuous navigation world (8 headings, random starts), Double DQN with and
  without learned safety values (Eq. 22-23), 480,000 env steps per run; Monte Carlo
  success of the greedy policy every 15 episodes.
base: ../deep/nav_dqn.yaml
runs: 3
set: [train.eval_every=15, train.eval_episodes=200]
variants:
  - name: without safety values
    set: [safety.enabled=false]
  - name: learned safety values
    set: [safety.enabled=true, safety.samples=16]
