# TD3's fast setting: DDPG's (configs/ddpg-fast.yaml) with TD3's twin critics' minimum, the one
# of TD3's three changes to DDPG it keeps (no target smoothing, no delayed actor). Trained until
# a checkpoint succeeds on all 48 validation episodes (two models that stopped at 95 % tested
# below it); key by key against the paper in docs/training.md (The fast recipes, key by key).
extends: ddpg-fast.yaml
name: td3-fast
policy: td3
algorithm:
  target_noise: 0.0
  policy_delay: 1
training:
  stop_when: {validation_success: 1.0}
