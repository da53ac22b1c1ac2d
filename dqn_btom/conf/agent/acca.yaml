# The ACC assistant: suggest +0.2 s / -0.2 s / keep to suit the driver (eq. 4).
# acc_checkpoint: a trained ACC's checkpoint; null drives with the classical ACC.
# Why these learner settings: docs/reference/deviations.md.
defaults:
  - /agent_schema/acca@_here_  # its keys typed by dqn_btom/pipeline/schema.py
  - _self_

name: acca
acc_checkpoint: null
use_belief: true
env:
  reward:
    scale: 0.1   # eq. (4)'s shape; Q-values of order 10 rather than 1,000 under a Huber loss
dqn:
  learning_rate: 1.0e-3
  gamma: 0.9     # a 100 s horizon (ten 10 s intervals)
  batch_size: 32
  target_update_interval: 50
  exploration_fraction: 0.3
