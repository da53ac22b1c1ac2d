# grids/paper_leadmix.yaml's two-frame lead-mix ACC trained 900 episodes instead of 600 (issue 41: a
# pilot on clear noon seed 1 held the aggressive driver's oracle to 0.75 where 600 episodes gave 0.02;
# docs/notebook/learned_acc.md, "Longer training"). Everything else as grids/paper_leadmix.yaml:
# dqn-btom-reproduce --grid grids/paper_leadmix_long.yaml
name: paper_leadmix_long
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
acc: [experiment.episodes=900, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000, agent.env.world.camera.height=36,
      agent.env.world.camera.width=64, agent.env.world.camera.fov_deg=40,
      agent.frame_stack=2, "agent.env.lead_mix=[sinusoidal]", "agent.env.lead_start_range=[0,16]"]
acca: [agent.env.acc.world.camera.height=36, agent.env.acc.world.camera.width=64,
       agent.env.acc.world.camera.fov_deg=40, agent.env.acc.frame_stack=2]
safety_drives: 1000
threads: 1
