# A hard braking event: cruising at 12 m/s, the lead brakes at up to 5 m/s^2 (harder than the ego's
# 3.5 m/s^2 limit) down to 2 m/s, holds, then speeds up again.
initial_speed: 12.0
initial_distance: 25.0
schedule:
  - [10.0, 2.0]
  - [16.0, 12.0]
max_decel: 5.0
max_accel: 2.0
speed_gain: 4.0
