# The ACC: follow the lead from pixels (eq. 3), tracking the set gap the assistant chooses.
# env: any ACCConfig key (reward, accelerations, ...). Why each setting: README, "Deviations from the paper".
name: acc
frame_stack: 1
env:
  set_gap_range: [1.2, 7.0]      # a new set gap every episode, so the ACC learns to follow any of them
  initial_gap_range: [1.2, 7.0]  # each episode starts following at a random gap, not only 15 m behind
  reward:
    scale: 0.01         # eq. (3)'s shape, Q-values of order 1: at scale 1 the Huber loss barely sees the -200
    gap_tracking: 20.0  # +20 per s closer than 2 s to the set gap: outweighs eq. (3)'s pull to the green zone

dqn:
  learning_rate: 3.0e-4
  gamma: 0.9           # a short horizon: the gap responds within seconds
  n_step: 3
  double_dqn: true
  batch_size: 32
  target_update_interval: 200
  exploration_fraction: 0.3
