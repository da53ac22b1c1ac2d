# The lead's speed swings sinusoidally, 10 +- 4 m/s with a 16 s period.
initial_speed: 10.0
initial_distance: 20.0
sinusoid_amplitude: 4.0
sinusoid_period: 16.0
