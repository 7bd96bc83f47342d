# Search for ddqn-fast's keys over the six training conditions of the paper study; keys and
# their meaning: docs/tuning.md. `tether tune configs/tune/ddqn.yaml --out runs/tune-ddqn`.
name: ddqn-robust
base: configs/ddqn-fast.yaml
params:
  algorithm.learning_rate: {low: 1.0e-4, high: 1.0e-3, log: true}
  algorithm.gamma: {low: 0.97, high: 0.995}
  algorithm.epsilon_decay_per_step: {low: 1.0e-6, high: 2.0e-5, log: true}
  algorithm.n_step: {type: int, low: 1, high: 5}
  algorithm.hidden_sizes: {choices: [[64, 128], [128, 128], [256, 256]]}
  training.updates_per_env_tick: {low: 0.0625, high: 1.0, log: true}
  # The paper's reward values a move's direction, not its speed (docs/training.md, learning target).
  algorithm.progress_reward_per_m: {low: 0.0, high: 40.0}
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
