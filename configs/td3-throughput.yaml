# TD3, throughput mode: 16 environments per simulator and one learning update per 16
# environment ticks (paper mode: one per tick). TD3's exploration noise has no schedule, so
# nothing else changes; the trade-off is fewer updates per collected transition.
name: td3-throughput
seed: 0
policy: td3
message_log: false
episodes:
  count: 1000
  robots: 4
  scenario: open
sims:
  processes: 1
  envs: 16
training:
  updates_per_env_tick: 0.0625
  checkpoint_every_episodes: 10
