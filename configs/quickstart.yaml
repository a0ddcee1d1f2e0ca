# A short run of the paper's Example 1 with safety values (about ten seconds):
# 3 runs x 1,000 episodes x 200 steps. deepqsq train configs/quickstart.yaml
env:
  id: deepqsq/SafeAbsorbingGrid-v0
task:
  formula: (FG a | FG b) & G !c
train:
  runs: 3
  episodes: 1000
  steps_per_episode: 200
