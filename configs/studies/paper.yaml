# The paper's study (Bloom, Mukherjee and Pinciroli, IROS 2022): five experiments over 24
# trained models, every test point 500 greedy episodes on the fixed test seeds. Keys:
# docs/study.md. The cells train in throughput mode, the configuration that reaches the
# paper's level fastest on a CPU (docs/training.md), with fewer episodes than the paper's
# 1,000 and a gate curriculum twice as fast; the report names this next to every number.
name: paper
methods: [dqn, ddqn, ddpg, td3]
seeds: [0]
training:
  dqn:  {config: configs/dqn-throughput.yaml,  set: {episodes.count: 400}}
  ddqn: {config: configs/ddqn-throughput.yaml, set: {episodes.count: 400}}
  ddpg: {config: configs/ddpg-throughput.yaml, set: {episodes.count: 700}}
  td3:  {config: configs/td3-throughput.yaml,  set: {episodes.count: 700}}
conditions:
  open: {}
  fail50: {failures: 0.5}
  cyl2: {scenario: cylinders, obstacles: 2}
  # The paper's curriculum shrinks the opening from 10 m by 0.5 m every 50 episodes, to 4 m at
  # episode 600; here every 25 episodes, to 4 m at episode 300, so that a 400-episode cell still
  # trains 100 episodes at the final opening.
  gate: {scenario: gate, gate_curriculum: true, set: {episodes.gate_curriculum.every_episodes: 25}}
selection: {episodes: 20, every: 2}
test_episodes: 500
test_envs: 64
retries: 2
paper: configs/studies/paper-numbers.yaml
experiments:
  scalability:
    train: [4r-open, 8r-open]
    test: [{robots: 2}, {robots: 4}, {robots: 6}, {robots: 8}, {robots: 10}]
  resilience:
    train: [4r-open, 4r-fail50, 8r-open, 8r-fail50]
    test: [{failures: 0.0}, {failures: 0.25}, {failures: 0.5}, {failures: 0.75}]
  obstacles:
    train: [4r-open, 4r-cyl2]
    test: [{scenario: cylinders, obstacles: 2}, {scenario: cylinders, obstacles: 4}]
  gate:
    train: [4r-gate]
    test: [{scenario: gate, gate_opening_m: 4.0}]
  # The trajectory figures: the first 16 test episodes of each point are also kept as message
  # logs, and the report draws successes and failures of each method's best model there.
  trajectories_cyl4:
    train: [4r-open, 4r-cyl2]
    test: [{scenario: cylinders, obstacles: 4}]
    record_episodes: 16
  trajectories_gate:
    train: [4r-gate]
    test: [{scenario: gate, gate_opening_m: 4.0}]
    record_episodes: 16
