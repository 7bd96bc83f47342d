# Search for ddpg-fast's keys over the six training conditions of the paper study; keys and
# their meaning: docs/tuning.md. `tether tune configs/tune/ddpg.yaml --out runs/tune-ddpg`.
name: ddpg-robust
base: configs/ddpg-fast.yaml
params:
  algorithm.learning_rates: {choices: [td3, ddpg]}
  algorithm.gamma: {low: 0.97, high: 0.995}
  algorithm.reward_scale: {low: 0.01, high: 1.0, log: true}
  algorithm.exploration_noise: {low: 0.05, high: 0.3}
  algorithm.n_step: {type: int, low: 1, high: 5}
  algorithm.actor_hidden_sizes: {choices: [[64, 64], [256, 256], [400, 300]]}
  algorithm.critic_hidden_sizes: {choices: [[64, 64], [256, 256], [400, 300]]}
  training.updates_per_env_tick: {low: 0.0625, high: 1.0, log: true}
# Judged on the paper study's training conditions at once (configs/studies/paper.yaml), so that
# a recipe is robust rather than tuned to one arena.
conditions:
  4r-open: {}
  4r-gate: {episodes.scenario: gate, episodes.gate_curriculum.enabled: true,
            episodes.gate_curriculum.every_episodes: 15}
  4r-cyl2: {episodes.scenario: cylinders, episodes.obstacles: 2}
  4r-fail50: {episodes.failure_max_fraction: 0.5}
  2r-open: {episodes.robots: 2}
  8r-open: {episodes.robots: 8}
# Training seeds the study does not train with (0, 1, 2); validation is on the validation seeds
# (the early stop), never the test seeds.
seeds: [100]
objective: {measure: env_ticks, penalty: 1.0}
budget: {trials: 40, episodes: 300}
pruner: {kind: median, startup_trials: 5, warmup_steps: 0}
sampler: {seed: 0, startup_trials: 10}
