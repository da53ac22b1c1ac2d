# @package _global_
# The paper's set-up (Results): 100 episodes of 15 steps, 30 s time-out, lead at 8 m/s 15 m ahead,
# initial set gap 5 s.
experiment:
  name: paper
  episodes: 100
  max_steps: 15
  time_limit: 30.0
  initial_set_gap: 5.0
  learning_starts: 200
  buffer_size: 10000
  eval_episodes: 10
  checkpoint_interval: 300
