# Local parallel runs through joblib: `dqn-btom-train -m hydra/launcher=local ...`; each run uses
# `threads` torch threads, so n_jobs * threads should not exceed the cores.
defaults:
  - joblib

n_jobs: 2
