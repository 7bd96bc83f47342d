# DQN, throughput mode: 8 environments per simulator and one learning update per 4
# environment ticks (paper mode: one per tick). ε decays 4x faster per update so that it
# reaches its floor after the same number of environment ticks as in the paper.
name: dqn-throughput
seed: 0
policy: dqn
message_log: false
algorithm:
  epsilon_decay_per_step: 4.0e-6
episodes:
  count: 1000
  robots: 4
  scenario: open
sims:
  processes: 1
  envs: 8
training:
  updates_per_env_tick: 0.25
  checkpoint_every_episodes: 10
