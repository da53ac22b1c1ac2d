# Wants a gap that is safe in all circumstances (Figure 3b's green zone): about 4.3 s in clear weather
# (Table 1's successful mean), 0.8 s more on a wet road.
preferred_gap: 4.3
tolerance: 0.6
rationality: 12.0
reaction_time: 1.0
weather_offsets:
  wet_sunset: 0.8
visibility_offset: 1.0
