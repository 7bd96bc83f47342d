# DDPG, throughput mode: TD3's (configs/td3-throughput.yaml) with DDPG's one critic, no target
# smoothing and no delayed actor.
extends: td3-throughput.yaml
name: ddpg-throughput
policy: ddpg
