# DDQN with the fast DQN setting (configs/dqn-fast.yaml); key by key against the paper in
# docs/training.md (The fast recipes, key by key) and docs/algorithms/dqn.md.
extends: dqn-fast.yaml
name: ddqn-fast
policy: ddqn
