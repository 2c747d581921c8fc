# 16-trial sweep of the goal skill (issue 10): Ray's overhead and the seeds the shipped
# Goal network is chosen from (docs/TRAINING.md, "Choosing the shipped Goal network").
#   daac sweep benchmarks/sweep_goal16.yaml --out sweeps/goal16
skill: goal
preset: pqn_goal
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]
eval: {scenario: goal-training, episodes: 1000, seed: 200000}
name: goal16
max_concurrent: 1   # one CPU slot of the shared machine; 2 on a machine of your own
