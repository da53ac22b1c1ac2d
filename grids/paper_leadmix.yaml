# The paper's grid with the learned ACC of issue 41's lead-mix variant: two stacked frames a decision
# apart, trained behind the sinusoidal lead started 0-16 s into its profile instead of the paper's
# constant lead (docs/notebook/learned_acc.md, "The two-frame lead-mix ACC through its checked-twice
# shield"). Everything else as grids/paper.yaml: dqn-btom-reproduce --grid grids/paper_leadmix.yaml
name: paper_leadmix
experiment: paper
seeds: [0, 1, 2]
weathers: [clear_noon, wet_sunset]
drivers: [aggressive, conservative]
overrides: []
acc: [experiment.episodes=600, experiment.learning_starts=400, experiment.eval_interval=1000,
      experiment.checkpoint_interval=3000, agent.env.world.camera.height=36,
      agent.env.world.camera.width=64, agent.env.world.camera.fov_deg=40,
      agent.frame_stack=2, "agent.env.lead_mix=[sinusoidal]", "agent.env.lead_start_range=[0,16]"]
acca: [agent.env.acc.world.camera.height=36, agent.env.acc.world.camera.width=64,
       agent.env.acc.world.camera.fov_deg=40, agent.env.acc.frame_stack=2]
safety_drives: 1000
threads: 1
