# A tiny study for tests and for trying `tether study` out: two DDQN cells of a few short
# episodes (80-tick episodes: nothing is learned), tested at six points of four episodes.
# It exercises every part of a real study — training, selection, tests, recorded episodes,
# results, figures and report — in about a minute on 2 cores.
name: smoke
methods: [ddqn]
seeds: [0]
training:
  ddqn: {config: configs/ddqn-throughput.yaml, label: ddqn-throughput, set: {episodes.count: 3}}
conditions:
  open: {}
  fail50: {failures: 0.5}
set:
  world.max_ticks: 80
  sims.envs: 2
  training.checkpoint_every_episodes: 1
  training.tensorboard: false
selection: {episodes: 2, every: 2}
test_episodes: 4
test_envs: 4
retries: 1
paper: configs/studies/paper-numbers.yaml
experiments:
  scalability:
    train: [2r-open]
    test: [{robots: 2}, {robots: 3}]
  resilience:
    train: [2r-open, 2r-fail50]
    test: [{failures: 0.0}, {failures: 0.5}]
  trajectories:
    train: [2r-open]
    test: [{scenario: cylinders, obstacles: 1}]
    record_episodes: 2
