# The paper's grid, run by `make reproduce` (dqn-btom-reproduce --grid grids/paper.yaml).
# Every run is a dqn-btom-train run; `overrides` go to every run, `acc` / `acca` to that stage only.
name: paper
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
# the ACC: 600 episodes of 15 s (9,000 env steps, an update every second step), best.pt chosen every
# 1,000 steps on validation set gaps, checkpoints every 3,000 (docs/reference/deviations.md)
# the camera of both stages: 36x64 with a 40 deg lens (the paper's 720x1280 / 20; the default is 72x128,
# 60 deg): faster, tracking as well (docs/notebook/learned_acc.md, "The camera")
acc: [experiment.episodes=600, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000, agent.env.world.camera.height=36,
      agent.env.world.camera.width=64, agent.env.world.camera.fov_deg=40]
acca: [agent.env.acc.world.camera.height=36, agent.env.acc.world.camera.width=64,
       agent.env.acc.world.camera.fov_deg=40]
# the safety campaign (dqn-btom-safety): drives per lead preset and weather, shared among the seeds
safety_drives: 1000
# jobs: N caps the runs side by side; left out, as many as the cores allow (cores / threads)
threads: 1   # torch threads per run
