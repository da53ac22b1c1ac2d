# SLURM through submitit: `dqn-btom-train -m hydra/launcher=slurm hydra.launcher.partition=NAME ...`.
# One job per run; each run uses 2 CPU threads (threads=2), no GPU.
defaults:
  - submitit_slurm

cpus_per_task: 2
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 8
timeout_min: 120
array_parallelism: 64
