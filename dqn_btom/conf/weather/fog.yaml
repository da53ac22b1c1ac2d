# Dense fog (CARLA's fog_density raised): the scene dissolves into grey with distance, meteorological
# visibility 3 / 0.04 = 75 m.
sky_zenith: [190, 190, 195]
sky_horizon: [205, 205, 208]
road_near: [105, 105, 110]
road_far: [140, 140, 145]
verge: [85, 120, 70]
lane_mark: [235, 235, 235]
lead_body: [30, 70, 190]
lead_window: [25, 30, 40]
lead_dark: [20, 20, 22]
taillight: [170, 20, 20]
brake_light: [255, 40, 40]
illumination: 0.8
contrast: 0.85
fog_density: 0.04
fog_colour: [200, 200, 204]
noise_std: 3.0
visibility: 0.45
