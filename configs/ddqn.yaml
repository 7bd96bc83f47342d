# DDQN on the open arena with 4 robots: the paper's setting (configs/base/paper.yaml), 1,000 episodes.
# Hyperparameters are the paper's defaults (learner/dqn.py); override them under `algorithm:`.
extends: base/paper.yaml
name: ddqn-open-4
policy: ddqn
