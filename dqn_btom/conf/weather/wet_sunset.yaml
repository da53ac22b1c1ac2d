# CARLA's WetSunset: a low sun straight ahead glares into the lens, the lead's rear is back-lit and
# dim, the wet road is dark and mirrors the taillights, contrast is low and the sensor is noisy.
sky_zenith: [70, 75, 120]
sky_horizon: [235, 150, 90]
road_near: [45, 42, 48]
road_far: [120, 90, 80]
verge: [55, 55, 40]
lane_mark: [150, 140, 130]
lead_body: [30, 70, 190]
lead_window: [25, 30, 40]
lead_dark: [20, 20, 22]
taillight: [170, 20, 20]
brake_light: [255, 40, 40]
illumination: 0.45
contrast: 0.6
glare_strength: 120.0
glare_position: [0.55, 0.40]
glare_radius: 0.3
wetness: 0.7
noise_std: 9.0
visibility: 0.55
