# @package _global_
# A smoke preset: a few episodes, a small camera and network, done in seconds.
experiment:
  name: quick
  episodes: 4
  max_steps: 6
  time_limit: 30.0
  initial_set_gap: 5.0
  learning_starts: 8
  buffer_size: 500
  eval_episodes: 2
  checkpoint_interval: 6
  perception_frames: 300   # the ACC shield's perception: a smoke test of it
  perception_epochs: 1
camera_size: [36, 64]
backbone:
  width: 8
