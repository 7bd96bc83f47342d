# The tiny search tests/test_tune.py runs: two DDQN trials of one 2-episode run each (80-tick
# episodes: nothing is learned, so every run misses the target and counts the budget plus its
# penalty). Its one checkpoint is never validated (training_success 1: no training episode
# succeeds), which saves a validation's processes; the pruner still hears of it.
name: tiny
base: configs/ddqn-fast.yaml
set:
  world.max_ticks: 80
  sims.envs: 2
  training.checkpoint_every_episodes: 2
  training.tensorboard: false
  training.stop_when: {validation_success: 0.5, validation_episodes: 2, training_success: 1.0}
params:
  algorithm.learning_rate: {low: 1.0e-4, high: 1.0e-3, log: true}
  algorithm.hidden_sizes: {choices: [[16], [32, 32]]}
conditions:
  open: {}
seeds: [100]
budget: {trials: 2, episodes: 2}
heartbeat_s: 1
