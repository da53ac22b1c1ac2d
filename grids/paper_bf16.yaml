# The paper's grid in bfloat16 autocast (issue 14): the runs of grids/paper.yaml with
# agent.dqn.precision=bfloat16, to compare with the float32 grid before bfloat16 could be a default.
#   .venv/bin/dqn-btom-reproduce --grid grids/paper_bf16.yaml --results results-bf16 --force
#   .venv/bin/python tools/compare_grids.py results/summary.json results-bf16/summary.json --names float32 bfloat16
# Its one recorded run (AVX-512 EPYC, 2026-12-21, on that day's 600-episode one-frame ACC) is kept in git
# history, not in the tree: git show 5f055a6:results-bf16/README.md (docs/notebook/performance.md,
# "The bfloat16 grid, measured"). tests/pipeline/paper/test_reproduce.py keeps it the paper grid's runs.
name: paper_bf16
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: [agent.dqn.precision=bfloat16]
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
