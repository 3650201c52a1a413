# The paper's comparison on modbot's learnable grasp-and-lift (task preset 'learn': 25 Hz, 4 s
# episodes, the paper's reward and 10 cm success; docs/results.md): every paper configuration,
# plus three-sac and two SAC agents with a joint-action critic, × 5 seeds, 150 K steps at most,
# stopping a run once 5 evaluations in a row (25 K steps) reach 80 %. SAC-only systems learn with
# the grasp/ switches (SAC preset 'learn', 40 scripted-expert episodes as half of every batch);
# systems with PPO or a meta-agent learn on-policy, without demonstrations. grasp/two-sac
# without demonstrations (grasp/ablation/no-demos, here with the study's steps and stop rule) is
# the control that compares SAC with PPO on equal terms; it runs after the on-policy-only
# systems, so that the SAC-against-PPO comparison is whole before sac-ppo and the meta-agent.
# Those two keep their learners' own presets, so their SAC agents run the 'faithful' SAC preset
# (50 gradient steps per 600 env steps, 12× fewer than 'learn'); grasp/ablation/faithful-sac
# (two SAC agents with that preset, no demonstrations) is their control.
#
# The experiments are listed in the order they run (each with all its seeds), so a study cut
# short still holds whole comparisons: resume it with the same command. The order is not part of
# any task's fingerprint; the on-policy-only systems (minutes per run) come before those that
# carry SAC agents without demonstrations (up to 150 K gradient steps per agent).
#
#   modbot study run reproduce-learn --out runs/studies/reproduce-learn
#   modbot study report runs/studies/reproduce-learn
name: reproduce-learn
description: The paper's 8 configurations + three-sac + two-sac-joint-critic (+ two-sac without demonstrations, with the 'learn' and with the 'faithful' SAC preset) on the learnable grasp-and-lift, 5 seeds, early stop at 80 % held for 25 K steps.
experiments:
  - grasp/two-sac
  - grasp/centralized-sac
  - grasp/paper/split-sac
  - grasp/three-sac
  - grasp/paper/two-sac-joint-critic
  - grasp/paper/two-ppo
  - grasp/paper/centralized-ppo
  - grasp/paper/split-ppo
  - grasp/ablation/no-demos           # grasp/two-sac without demonstrations: SAC vs PPO on equal terms
  - grasp/paper/sac-ppo
  - grasp/paper/meta-ppo-two-sac
  - grasp/ablation/faithful-sac       # two SAC agents with the faithful SAC preset, no demonstrations: the control for sac-ppo and the meta-agent
seeds: [0, 1, 2, 3, 4]
steps: 150000
stop_when: {success_rate: 0.8, consecutive: 5}
evaluation: {episodes: 100}
compare:
  - [grasp-split-sac, grasp-centralized-sac]   # the paper's headline: split head vs centralized
  - [grasp-two-sac, grasp-centralized-sac]     # independent learners vs centralized
  - [grasp-two-sac, grasp-two-ppo]             # SAC vs PPO (SAC with demonstrations)
  - [grasp-two-sac-no-demos, grasp-two-ppo]     # SAC vs PPO, neither with demonstrations
  - [grasp-centralized-sac, grasp-centralized-ppo]
  - [grasp-split-ppo, grasp-centralized-ppo]   # the split head, with PPO
  - [grasp-two-ppo, grasp-centralized-ppo]     # independent learners, with PPO
  - [grasp-meta-ppo-two-sac, grasp-two-sac-faithful]  # the meta-agent against its two SAC agents alone (same SAC preset, no demonstrations)
  - [grasp-sac-ppo, grasp-two-sac-faithful]    # PPO + SAC against two SAC (same SAC preset, no demonstrations)
  - [grasp-two-sac-faithful, grasp-two-ppo]    # SAC vs PPO with the paper's own presets, neither with demonstrations
  - [grasp-two-sac-no-demos, grasp-two-sac-faithful]  # SAC preset 'learn' against 'faithful' (12× the gradient steps, LayerNorm critics)
  - [grasp-three-sac, grasp-two-sac]
  - [grasp-two-sac-joint-critic, grasp-two-sac]  # a critic of both agents' actions (MADDPG's)
