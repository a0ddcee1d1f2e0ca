description: >-
  The Reward Machines benchmark's Office single task (office/t3), 100,000 env steps per
  run, 60 runs per learner as published: our recommended tabular learner
  (configs/benchmarks/office_t3.yaml: counterfactual updates and planning), the same
  without planning (CRM-like) and plain Q-learning over the product. Run with
  deepqsq compare configs/benchmarks/office_compare.yaml --out runs/office, then
  python scripts/rm_benchmark.py --compare runs/office --suite office-single.
base: office_t3.yaml
runs: 60
set: []
variants:
  - name: tabular + counterfactual + planning
    set: []
  - name: tabular + counterfactual (CRM-like)
    set: [agent.planning_sweeps=0]
  - name: Q-learning over the product
    set: [agent.planning_sweeps=0, agent.counterfactual=false]
