# Like Scenario Runner's FollowLeadingVehicle: the lead drives at 10 m/s, then brakes to a full stop
# (before an intersection) and stays there.
initial_speed: 10.0
initial_distance: 20.0
schedule:
  - [18.0, 0.0]
max_decel: 3.0
