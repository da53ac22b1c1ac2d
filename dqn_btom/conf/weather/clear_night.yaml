# CARLA's ClearNight: darkness; the ego's headlights light the road and the lead's rear, which fades
# with distance, while its taillights stay bright.
sky_zenith: [5, 8, 20]
sky_horizon: [20, 25, 40]
road_near: [95, 95, 100]
road_far: [95, 95, 100]
verge: [50, 70, 40]
lane_mark: [230, 230, 220]
lead_body: [30, 70, 190]
lead_window: [25, 30, 40]
lead_dark: [20, 20, 22]
taillight: [200, 25, 25]
brake_light: [255, 60, 60]
illumination: 0.06
headlights: true
headlight_range: 30.0
noise_std: 6.0
visibility: 0.6
