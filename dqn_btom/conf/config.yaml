# dqn-btom-train / dqn-btom-eval: one run per config. Pick one option per group, override any key.
defaults:
  - schema   # the structured schema (dqn_btom/pipeline/schema.py) first: everything below is checked against it
  - agent: acc
  - weather: clear_noon
  - lead: constant
  - driver: conservative
  - backbone: xception_lite
  - experiment: paper
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

seed: 0
progress: true   # a tqdm bar, shown only when stdout is a terminal
resume: false    # continue this run folder's last checkpoint
reuse: false     # a finished run of the same config here is kept; an interrupted one resumes
threads: 2       # torch threads
checkpoint: null # dqn-btom-eval: the checkpoint to evaluate
episodes: 20     # dqn-btom-eval: greedy episodes

hydra:
  help:  # Hydra's own help page, named for our command (its default opens "train is powered by Hydra")
    app_name: dqn-btom-train
    header: |
      dqn-btom-train: train the learned ACC (agent=acc), the ACC assistant (agent=acca) or a DQN on a
      Gym env (agent=gym). Every run is validated before anything is written; a run folder holds
      config.yaml, tensorboard/, checkpoints/ and metrics.json. dqn-btom-eval checkpoint=PATH evaluates
      one; -m sweeps comma-separated values. Guide: docs/guide/usage.md, docs/guide/configuration.md.
    footer: |
      Examples: dqn-btom-train agent=acc weather=wet_sunset seed=1
                dqn-btom-train -m agent=acca driver=aggressive,conservative seed=0,1,2
      A group's option may come from your own folder: --config-dir DIR with DIR/driver/NAME.yaml.
  output_subdir: null   # we write the resolved config ourselves, after it validated
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [progress, resume, reuse, threads]
  run:
    dir: runs/${agent.name}/${experiment.name}/${now:%Y%m%d-%H%M%S-%f}  # microseconds: two runs started together stay apart
  sweep:
    dir: runs/multirun/${experiment.name}-${now:%Y%m%d-%H%M%S}
    subdir: ${hydra:job.override_dirname}
