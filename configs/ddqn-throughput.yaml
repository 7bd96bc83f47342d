# DDQN, throughput mode: DQN's (configs/dqn-throughput.yaml) with Double DQN's targets.
extends: dqn-throughput.yaml
name: ddqn-throughput
policy: ddqn
