# The default job of docker/compose.yaml: a SHORTENED training run, to see the whole pipeline train — 24 episodes of DDQN
# in throughput mode (the paper trains 1,000; see configs/ddqn.yaml and docs/training.md).
# Two simulator processes of four environments each; one learning update per 4 env ticks.
name: ddqn-short
seed: 0
policy: ddqn
message_log: false
algorithm:
  epsilon_decay_per_step: 4.0e-6
episodes:
  count: 24
  robots: 4
  scenario: open
sims:
  processes: 2
  envs: 4
training:
  updates_per_env_tick: 0.25
  checkpoint_every_episodes: 8
