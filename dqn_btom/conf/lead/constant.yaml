# The paper's scenario (Results, section 3): the lead cruises at 8 m/s, 15 m ahead.
initial_speed: 8.0
initial_distance: 15.0
