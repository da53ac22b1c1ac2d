# The paper's grid in bfloat16 autocast (issue 14): the same runs as grids/paper.yaml with
# agent.dqn.precision=bfloat16, to compare with the float32 grid before bfloat16 could be a default.
#   .venv/bin/dqn-btom-reproduce --grid grids/paper_bf16.yaml --results results-bf16 --force
#   .venv/bin/python tools/compare_grids.py results/summary.json results-bf16/summary.json --names float32 bfloat16
# Its one recorded run (AVX-512 EPYC, 2026-12-21) is kept in git history, not in the tree:
#   git show 5f055a6:results-bf16/README.md   (docs/notebook/performance.md, "The bfloat16 grid, measured")
name: paper_bf16
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: [agent.dqn.precision=bfloat16]
acc: [experiment.episodes=600, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000]
acca: []
# jobs: N caps the runs side by side; left out, as many as the cores allow (cores / threads)
threads: 1
