description: >-
  The Reward Machines benchmark's Craft single task (craft/t10) on maps 1-10, 6 runs per
  map, 2,000,000 env steps per run, as published: our recommended tabular learner
  (configs/benchmarks/craft_t10.yaml) and the same without planning (CRM-like). Variants
  are named "<learner> / M<map>"; python scripts/rm_benchmark.py --compare DIR
  --suite craft-single pools each learner's maps.
base: craft_t10.yaml
runs: 6
set: []
variants:
  - name: tabular + counterfactual + planning / M1
    set: [env.kwargs.map=1]
  - name: tabular + counterfactual + planning / M2
    set: [env.kwargs.map=2]
  - name: tabular + counterfactual + planning / M3
    set: [env.kwargs.map=3]
  - name: tabular + counterfactual + planning / M4
    set: [env.kwargs.map=4]
  - name: tabular + counterfactual + planning / M5
    set: [env.kwargs.map=5]
  - name: tabular + counterfactual + planning / M6
    set: [env.kwargs.map=6]
  - name: tabular + counterfactual + planning / M7
    set: [env.kwargs.map=7]
  - name: tabular + counterfactual + planning / M8
    set: [env.kwargs.map=8]
  - name: tabular + counterfactual + planning / M9
    set: [env.kwargs.map=9]
  - name: tabular + counterfactual + planning / M10
    set: [env.kwargs.map=10]
  - name: tabular + counterfactual (CRM-like) / M1
    set: [env.kwargs.map=1, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M2
    set: [env.kwargs.map=2, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M3
    set: [env.kwargs.map=3, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M4
    set: [env.kwargs.map=4, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M5
    set: [env.kwargs.map=5, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M6
    set: [env.kwargs.map=6, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M7
    set: [env.kwargs.map=7, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M8
    set: [env.kwargs.map=8, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M9
    set: [env.kwargs.map=9, agent.planning_sweeps=0]
  - name: tabular + counterfactual (CRM-like) / M10
    set: [env.kwargs.map=10, agent.planning_sweeps=0]
