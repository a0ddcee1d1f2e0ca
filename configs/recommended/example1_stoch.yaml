# Example 1, stochastic moves (0.1 slip to each side): the settings we recommend
# (docs/reproduction.md, "Recommended settings"). The paper's budget and task; changed
# from configs/paper/example1_stoch_safe.yaml:
#   agent.planning_sweeps: 2  -- value iteration on the learned (MLE) model before each
#       episode: the values match Pmax within 0.04 (paper settings: 1.0) and every run
#       learns an optimal policy (paper settings: none of 50).
#   explore: ε from 0.3 down to 0.001, exponentially over the first 1,000 episodes.
#       With slips the model needs several tries of each move, more than ε = 1/episode
#       gives (with it, 4 runs in 5 settle on a 0.69-0.93 policy); starting at 0.3
#       instead of 1 and decaying fast keeps the unsafe visits of exploring low.
#   safety.shield: 0.5  -- moves whose estimated chance of a safe next state is below
#       0.5 (straight into c: 0.2) are never selected; moves next to c (0.9 safe) stay.
#   safety.shield_confidence: 0.95  -- ... once that is known with 95% confidence (the
#       Wilson upper bound of the tries is below 0.5; a move with no safe outcome is
#       blocked after 3 tries). With the bare estimate, a good move that slipped into c
#       in its first tries stayed blocked for good (1 run in 10: values off by 0.47-0.8,
#       a 0.92 policy); at 90% (blocked after 2) 2 runs in 45 still were.
#   agent.q_init: 1.0  -- untried moves look best until tried once (R-max with the plan;
#       the automaton's rejecting sink starts at 0). Without it some runs never try
#       bumping into a wall next to b, the only route with no slip into c.
# 45 runs (seeds 0-4, 100-104, ..., 800-804): every greedy and safe greedy policy optimal,
# value error <= 0.049; unsafe visits 514-741 per run on average (9 groups of 5) against
# 7,248 for Q-learning at the paper's settings.
env:
  id: deepqsq/SafeAbsorbingGrid-v0
  kwargs: {stochastic: true}
task:
  formula: (FG a | FG b) & G !c
  r_F: 0.99
  gamma_F: 0.99999
  on_violation: continue
agent:
  kind: tabular
  learning_rate: count
  epsilon_actions: learned
  planning_sweeps: 2
  q_init: 1.0
explore:
  kind: egreedy
  schedule: exponential
  start: 0.3
  end: 0.001
  decay_episodes: 1000
safety:
  enabled: true
  beta: 1.0
  mode: one_step
  update: global
  shield: 0.5
  shield_confidence: 0.95
train:
  runs: 5
  episodes: 10000
  steps_per_episode: 200
  seed: 0
