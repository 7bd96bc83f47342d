# DDPG's fast setting: the fast settings' common part (configs/base/fast.yaml) with 16
# environments, smaller networks (64-64 instead of the paper's 400-300) updated four times as
# often as in throughput mode, rewards scaled by 0.1, the TD3 paper's learning rates (1e-3) and
# 3-step returns; key by key in docs/training.md (The fast recipes, key by key).
extends: base/fast.yaml
name: ddpg-fast
policy: ddpg
algorithm:
  reward_scale: 0.1
  learning_rates: td3
  n_step: 3
  actor_hidden_sizes: [64, 64]
  critic_hidden_sizes: [64, 64]
sims:
  envs: 16
