# Stop-and-go traffic: 8 m/s, stop, wait, go again; the pattern repeats every 24 s.
initial_speed: 8.0
initial_distance: 15.0
schedule:
  - [0.0, 8.0]
  - [8.0, 0.0]
  - [16.0, 8.0]
repeat_every: 24.0
max_decel: 2.5
max_accel: 1.5
