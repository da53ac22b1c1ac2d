# The ACC: follow the lead from pixels (eq. 3), tracking the set gap the assistant chooses.
# env: any ACCConfig key (reward, accelerations, ...). Why each setting: docs/reference/deviations.md.
defaults:
  - /agent_schema/acc@_here_  # its keys typed by dqn_btom/pipeline/schema.py
  - _self_

name: acc
frame_stack: 1
env:
  set_gap_range: [1.2, 7.0]      # a new set gap every episode, so the ACC learns to follow any of them
  initial_gap_range: [0.8, 7.0]  # each episode starts following at a random gap, some below the 1.2 s floor
                                 # where the assistant's drivers hand back (docs/notebook/learned_acc.md)
  floor_share: 0.5               # half the episodes at the 1.2 s floor, where the aggressive driver lives
                                 # (docs/notebook/learned_acc.md, "The floor")
  near_set_share: 0.5            # half start within 0.3 s of the set gap: steady following, where the
                                 # assistant's ACC drives (docs/notebook/learned_acc.md, "Steady following")
  brake_light_share: 0.5         # half the frames show the lead's brake lights lit: trained behind a lead
                                 # that never brakes, the ACC read a lit lead too far, just as a braking
                                 # lead closes in (docs/notebook/learned_acc.md, "Brake lights and the braking onset")
  reward:
    scale: 0.01         # eq. (3)'s shape, Q-values of order 1: at scale 1 the Huber loss barely sees the -200
    gap_tracking: 60.0  # +60 per s closer than 2 s to the set gap: outweighs eq. (3)'s pull to the green zone

dqn:
  learning_rate: 1.0e-3
  gamma: 0.9           # a short horizon: the gap responds within seconds
  n_step: 3
  double_dqn: true
  batch_size: 32
  train_freq: 2        # an update every second env step: twice the experience for the same updates
  target_update_interval: 200
  exploration_fraction: 0.3
  aux_weight: 1.0      # regress gap, distance, closing speed and gap error from the image (the affordances)
  policy_ema: 0.01     # act with the average of the online weights over ~100 updates: a steadier policy
                       # between updates (docs/notebook/learned_acc.md, "The policy average")

head:                  # the Q head reads the affordances, the speed and the set gap (docs/notebook/learned_acc.md)
  depth: 2
  dueling: true
  affordances: true
  sees_image: false
