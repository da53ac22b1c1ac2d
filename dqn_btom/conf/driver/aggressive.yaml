# Wants to be as close as possible: 0.9 s, inside the red zone, so the best legal setting (the 1.2 s
# floor) still leaves some intervening. Weather hardly moves this driver.
preferred_gap: 0.9
tolerance: 0.6
rationality: 12.0
reaction_time: 0.7
weather_offsets:
  wet_sunset: 0.1
visibility_offset: 0.2
