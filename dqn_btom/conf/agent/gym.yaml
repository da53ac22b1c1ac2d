# Any Gymnasium env with vector observations, e.g. agent.env_id=CartPole-v1 backbone=mlp.
defaults:
  - /agent_schema/gym@_here_  # its keys typed by dqn_btom/pipeline/schema.py
  - _self_

name: gym
env_id: CartPole-v1
dqn:
  learning_rate: 1.0e-3
  double_dqn: true
  batch_size: 64
  train_freq: 256
  gradient_steps: 128
  target_update_interval: 128
  exploration_fraction: 0.16
  exploration_final: 0.04
