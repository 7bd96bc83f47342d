# DQN, throughput mode: 8 environments per simulator and one learning update per 4
# environment ticks (paper mode: one per tick). ε decays 4x faster per update so that it
# reaches its floor after the same number of environment ticks as in the paper.
extends: dqn.yaml
name: dqn-throughput
algorithm:
  epsilon_decay_per_step: 4.0e-6
sims:
  envs: 8
training:
  updates_per_env_tick: 0.25
