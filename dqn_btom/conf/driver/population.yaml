# A population of drivers (dqn_btom/drivers/population.py): each new run draws one from a fixed pool of
# 200, the held-out drivers (5 anchors at the edges, both presets among them, plus 19 of the pool) never.
# The keys outside `population` are the base driver's: what every drawn driver shares.
population:
  preferred_gap: [1.0, 6.5]     # s; the anchors add 0.9 (aggressive), 1.0 and 6.9
  tolerance: [0.4, 0.8]         # s
  rationality: [8.0, 16.0]
  reaction_time: [0.6, 1.2]     # s
  visibility_offset: [-0.7, 2.2]  # s per unit of visibility lost: wet sunset -0.3 to +1.0 s
  pool: 200
  held_out: 24
  seed: 2026
