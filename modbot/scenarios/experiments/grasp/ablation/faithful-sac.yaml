# grasp/two-sac with the SAC agents of the paper's mixed systems: the 'faithful' SAC preset
# (50 gradient steps after every 600 env steps, no LayerNorm critics) and no demonstrations.
# It is the control for grasp/paper/sac-ppo and grasp/paper/meta-ppo-two-sac, whose SAC agents
# keep that preset: against grasp/ablation/no-demos (SAC preset 'learn', one gradient step per
# env step) those comparisons would also differ by 12× in SAC gradient steps.
name: grasp-two-sac-faithful
description: "grasp/two-sac with the faithful SAC preset and no demonstrations (the control for sac-ppo and the meta-agent)."
env: learn
partition: two-sac
all_agents:
  preset: faithful
train:
  steps: 150000
  checkpoint_every: 10000
  stop_when: {success_rate: 0.8, consecutive: 5}
evaluation:
  every: 5000
  episodes: 50
seed: 0
