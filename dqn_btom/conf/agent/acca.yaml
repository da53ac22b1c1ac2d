# The ACC assistant: suggest +0.2 s / -0.2 s / keep to suit the driver (eq. 4).
# acc_checkpoint: a trained ACC's checkpoint; null drives with the classical ACC.
name: acca
acc_checkpoint: null
use_belief: true
env: {}
dqn:
  learning_rate: 1.0e-4
  batch_size: 32
  target_update_interval: 100
  exploration_fraction: 0.3
