# The paper's grid, run by `make reproduce` (dqn-btom-reproduce --grid experiments/paper.yaml).
# Every run is a dqn-btom-train run; `overrides` go to every run, `acc` / `acca` to that stage only.
name: paper
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
# the ACC: 600 episodes of 15 s (9,000 env steps, an update every second step), best.pt chosen every
# 1,000 steps on validation set gaps, checkpoints every 3,000 (docs/deviations.md)
acc: [experiment.episodes=600, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000]
acca: []
jobs: 2      # runs in parallel (Hydra's joblib launcher); jobs * threads <= cores
threads: 1   # torch threads per run
