# dqn-btom-drive: a person drives the embedded world in a browser while the assistant learns their gap.
# The training config's groups and keys (agent=acca: the assistant's env), and the session's drive.* keys
# (dqn_btom/drive/config.py). Guide: docs/guide/drive.md.
defaults:
  - drive_schema   # dqn_btom/drive/config.py: the training schema plus drive.*
  - agent: acca
  - weather: clear_noon
  - lead: constant
  - driver: population   # the observer assumes the population's nominal driver: a person is anyone
  - backbone: xception_lite
  - experiment: paper
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

seed: 0
threads: 1

hydra:
  output_subdir: null
  job:
    chdir: false
  run:
    dir: .
