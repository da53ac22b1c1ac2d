# One assistant for every driver (issue 13), run by `make reproduce-population`
# (dqn-btom-population --grid grids/population.yaml): one ACCA per weather and seed trained on the
# population (dqn_btom/conf/driver/population.yaml), evaluated on its 24 held-out drivers.
name: population
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
episodes: 400        # 6,000 intervals: about 40 drivers, 10 episodes each (600 measured worse: docs/notebook/population.md)
eval_episodes: 10    # per held-out driver: 150 intervals, 25 minutes of driving
change_after: 45     # the change drive: the second driver takes over after 45 intervals (7.5 min) ...
change_episodes: 6   # ... of 90
# production ACCs' fixed steps (Honda 1.1 / 1.5 / 2.1 / 2.8 s, Toyota 1.35 / 1.8 / 2.25, openpilot
# 1.25 / 1.45 / 1.75); below the 1.2 s floor a step is set at the floor
fixed_steps: [1.1, 1.25, 1.35, 1.45, 1.5, 1.75, 1.8, 2.1, 2.25, 2.8]
# the beliefs compared on changes of driver (belief-greedy on each): the assistant's belief (its drift),
# with only the change model named here; the assistant itself trains and drives with the change
# detector (overrides below)
beliefs:
  plain: {}
  hazard: {hazard: 0.03}
  change_detector: {change_threshold: 11.0, change_allowance: 0.05}
# Why each setting (every one measured in docs/notebook/population.md):
# - the assistant acts with the moving average of its weights (agent.dqn.policy_ema);
# - the ACC's two frames and camera: the learned ACC's, as grids/paper.yaml's `acca` stage sees it;
# - beyond the paper, a fourth action sets the gap the belief suggests at once (agent.env.set_to=belief;
#   the baselines use it too), so the set gap settles within a few interventions;
# - the belief's drift 0.0175 s per interval, not the paper grid's 0.02: with the set action drivers
#   intervene rarely, and 0.02 kept the 90% interval too wide;
# - gamma 0.5 (agent=acca's 0.9 elsewhere): a 20 s horizon; with the set action a choice's cost shows
#   within an interval or two ("The horizon");
# - the change detector: an allowance of 0.05 nats per observation (quiet stretches drain Page's
#   statistic, so the restarted belief has seen only the new driver) and the lowest threshold with at
#   most 0.5 false alarms per 10 h on training drivers in both weathers
#   (python -m dqn_btom.pipeline.population.detector_calibration; "The change detector")
overrides: [agent.env.belief.change_threshold=11.0, agent.env.belief.change_allowance=0.05,
            agent.env.belief.drift=0.0175, agent.dqn.policy_ema=0.01,
            agent.dqn.gamma=0.5,
            agent.env.set_to=belief,
            agent.env.acc.world.camera.height=36, agent.env.acc.world.camera.width=64,
            agent.env.acc.world.camera.fov_deg=40, agent.env.acc.frame_stack=2]
# the wet's own belief drift (after the shared one above, so it wins): per weather, the drift whose 90%
# interval covers training drivers nearest 90% of the time (python -m
# dqn_btom.pipeline.population.drift_calibration; docs/notebook/population.md, "A drift per weather")
weather_overrides:
  wet_sunset: [agent.env.belief.drift=0.025]
# the ACC in the car: the paper grid's learned ACC of the run's weather and seed (its ACC stage runs
# first and reuses what `make reproduce` trained); `classical` drives the constant-time-gap controller
acc: grids/paper.yaml
# jobs: N caps the runs side by side; left out, as many as the cores allow (cores / threads)
threads: 1
