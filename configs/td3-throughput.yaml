# TD3, throughput mode: 16 environments per simulator and one learning update per 16
# environment ticks (paper mode: one per tick). TD3's exploration noise has no schedule, so
# nothing else changes; the trade-off is fewer updates per collected transition.
extends: td3.yaml
name: td3-throughput
sims:
  envs: 16
training:
  updates_per_env_tick: 0.0625
