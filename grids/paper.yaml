# The paper's grid, run by `make reproduce` (dqn-btom-reproduce --grid grids/paper.yaml).
# Every run is a dqn-btom-train run; `overrides` go to every run, `acc` / `acca` to that stage only.
name: paper
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
# the ACC: 900 episodes of 15 s (13,500 env steps, an update every second step), best.pt chosen every
# 1,000 steps on validation set gaps, checkpoints every 3,000; two frames a decision apart, behind the
# paper's lead and the sinusoidal one, from 0-16 s into their profiles (issue 41: it tracks a moving
# lead and never collided in 10,000 campaign drives; docs/reference/deviations.md)
# the assistant: best.pt the best of its evaluations every 300 env steps, not its final weights
# the camera of both stages: 36x64 with a 40 deg lens (the paper's 720x1280 / 20; the default is 72x128,
# 60 deg): faster, tracking as well (docs/notebook/learned_acc.md, "The camera")
acc: [experiment.episodes=900, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000, agent.env.world.camera.height=36,
      agent.env.world.camera.width=64, agent.env.world.camera.fov_deg=40,
      agent.frame_stack=2, "agent.env.lead_mix=[sinusoidal]", "agent.env.lead_start_range=[0,16]"]
acca: [experiment.eval_interval=300, agent.env.acc.world.camera.height=36,
       agent.env.acc.world.camera.width=64, agent.env.acc.world.camera.fov_deg=40,
       agent.env.acc.frame_stack=2]
# the safety campaign (dqn-btom-safety): drives per lead preset and weather, shared among the seeds
safety_drives: 1000
# jobs: N caps the runs side by side; left out, as many as the cores allow (cores / threads)
threads: 1   # torch threads per run
