# DDPG on the open arena with 4 robots: the paper's setting (configs/base/paper.yaml), 1,000 episodes.
# Hyperparameters are the paper's defaults (learner/td3.py); override them under `algorithm:`.
extends: base/paper.yaml
name: ddpg-open-4
policy: ddpg
