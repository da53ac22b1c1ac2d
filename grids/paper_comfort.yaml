# The paper's grid with a price on the learned ACC's acceleration (`agent.env.reward.comfort=5`, -5·|a|
# per decision before eq. 3's scale): a wet ACC that chases its noisy reading of a far lead dithers
# around 5 s, where the conservative driver brakes (docs/notebook/learned_acc.md, "The conservative
# driver in the wet"). Everything else as grids/paper.yaml: dqn-btom-reproduce --grid grids/paper_comfort.yaml
name: paper_comfort
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
acc: [experiment.episodes=900, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000, agent.env.world.camera.height=36,
      agent.env.world.camera.width=64, agent.env.world.camera.fov_deg=40,
      agent.frame_stack=2, "agent.env.lead_mix=[sinusoidal]", "agent.env.lead_start_range=[0,16]",
      agent.env.reward.comfort=5]
acca: [experiment.eval_interval=300, agent.env.acc.world.camera.height=36,
       agent.env.acc.world.camera.width=64, agent.env.acc.world.camera.fov_deg=40,
       agent.env.acc.frame_stack=2]
safety_drives: 1000
threads: 1
