# The default job of docker/compose.yaml: a SHORTENED training run, to see the whole pipeline train — 24 episodes of DDQN
# in throughput mode (configs/ddqn-throughput.yaml; the paper trains 1,000, see configs/ddqn.yaml and docs/training.md).
# Two simulator processes of four environments each; one learning update per 4 env ticks.
extends: ddqn-throughput.yaml
name: ddqn-short
episodes:
  count: 24
sims:
  processes: 2
  envs: 4
training:
  checkpoint_every_episodes: 8
