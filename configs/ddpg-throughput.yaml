# DDPG, throughput mode (results in docs/results.md): 16 environments per simulator and one learning update per 16
# environment ticks (paper mode: one per tick). DDPG's exploration noise has no schedule, so
# nothing else changes; the trade-off is fewer updates per collected transition.
name: ddpg-throughput
seed: 0
policy: ddpg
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
