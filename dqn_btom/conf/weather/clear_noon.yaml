# CARLA's ClearNoon: high sun, dry asphalt, full contrast, a clean sensor.
sky_zenith: [90, 150, 230]
sky_horizon: [185, 210, 240]
road_near: [105, 105, 110]
road_far: [140, 140, 145]
verge: [85, 135, 60]
lane_mark: [235, 235, 235]
lead_body: [30, 70, 190]
lead_window: [25, 30, 40]
lead_dark: [20, 20, 22]
taillight: [170, 20, 20]
brake_light: [255, 40, 40]
visibility: 1.0
