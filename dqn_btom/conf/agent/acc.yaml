# The ACC: follow the lead from pixels (eq. 3). env: any ACCConfig key (reward, accelerations, ...).
name: acc
frame_stack: 1
env:
  set_gap_range: [1.2, 7.0]
  reward:
    scale: 0.01  # eq. (3)'s shape, Q-values of order 1: at scale 1 the Huber loss barely sees the -200

dqn:
  learning_rate: 1.0e-4
  batch_size: 32
  target_update_interval: 200
  exploration_fraction: 0.3
