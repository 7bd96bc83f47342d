# `make run`: DQN in throughput mode that stops once a checkpoint validates at 90 %
# (docs/training.md, The fast DQN setting). Provisional: configs/dqn-throughput.yaml plus the stop.
name: dqn-fast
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
  stop_when: {validation_success: 0.9, validation_episodes: 20, training_success: 0.5}
