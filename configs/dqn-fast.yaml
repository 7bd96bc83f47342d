# `make run`: the fastest DQN setting found on the 2-core development VM: the fast settings'
# common part (configs/base/fast.yaml: gamma 0.99, which keeps the values from drifting once the
# policy is good, greedy actions from five checkpoints, the 95 % early stop) in DQN's throughput
# mode (8 environments, ε decaying 4x faster per update) with a 3x learning rate; key by key
# against the paper in docs/training.md (The fast recipes, key by key) and docs/algorithms/dqn.md.
extends: base/fast.yaml
name: dqn-fast
policy: dqn
algorithm:
  learning_rate: 3.0e-4
  epsilon_decay_per_step: 4.0e-6
sims:
  envs: 8
