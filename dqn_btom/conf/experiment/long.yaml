# @package _global_
# Beyond the paper: ten times the experience.
experiment:
  name: long
  episodes: 1000
  max_steps: 15
  time_limit: 30.0
  initial_set_gap: 5.0
  learning_starts: 1000
  buffer_size: 50000
  eval_episodes: 20
  checkpoint_interval: 3000
