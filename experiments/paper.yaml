# The paper's grid, run by `make reproduce` (dqn-btom-reproduce --grid experiments/paper.yaml).
# Every run is a dqn-btom-train run; `overrides` go to every run, `acc` / `acca` to that stage only.
name: paper
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
acc: [experiment.episodes=200]   # the ACC trains on 200 episodes (README, "Deviations from the paper")
acca: []
jobs: 2      # runs in parallel (Hydra's joblib launcher); jobs * threads <= cores
threads: 1   # torch threads per run
