# TD3's fast setting: throughput mode with smaller networks (64-64 instead of the paper's
# 400-300) updated four times as often, a shorter horizon (gamma 0.99), rewards scaled by 0.1 and
# the TD3 paper's learning rates (1e-3), 3-step returns, and greedy actions from the mean of the
# last five checkpoints' actors; of TD3's three changes to DDPG it keeps the twin critics'
# minimum, without target smoothing or the delayed actor. Trained until a checkpoint succeeds on
# all 48 validation episodes (two models that stopped at 95 % tested below it); key by key
# against the paper in docs/training.md (The fast DDPG and TD3 settings).
name: td3-fast
seed: 0
policy: td3
message_log: false
algorithm:
  gamma: 0.99
  reward_scale: 0.1
  learning_rates: td3
  n_step: 3
  greedy_ensemble: 5
  target_noise: 0.0
  policy_delay: 1
  actor_hidden_sizes: [64, 64]
  critic_hidden_sizes: [64, 64]
episodes:
  count: 1000
  robots: 4
  scenario: open
sims:
  processes: 1
  envs: 16
training:
  updates_per_env_tick: 0.25
  checkpoint_every_episodes: 10
  stop_when: {validation_success: 1.0, validation_episodes: 48, training_success: 0.5}
