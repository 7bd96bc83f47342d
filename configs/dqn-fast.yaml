# `make run`: the fastest DQN setting found on the 2-core development VM — throughput mode, a
# short horizon (gamma 0.99, which keeps the values from drifting once the policy is good) and a
# 3x learning rate — trained until a checkpoint validates at 95 % (46 of 48), its greedy actions
# from the mean Q values of a checkpoint and the four before it (greedy_ensemble: 5; training is
# unchanged); key by key against the paper in docs/training.md (The fast DQN setting).
name: dqn-fast
seed: 0
policy: dqn
message_log: false
algorithm:
  gamma: 0.99
  learning_rate: 3.0e-4
  epsilon_decay_per_step: 4.0e-6
  greedy_ensemble: 5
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
  stop_when: {validation_success: 0.95, validation_episodes: 48, training_success: 0.5}
