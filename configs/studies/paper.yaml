# The paper's study (Bloom, Mukherjee and Pinciroli, IROS 2022): five experiments over 24
# trained models, each trained on three seeds, every test point 500 greedy episodes on the fixed
# test seeds. Keys: docs/study.md. The cells train with the fast recipes (configs/*-fast.yaml:
# throughput mode, a shorter horizon, an early stop once a checkpoint validates at the cell's
# own setting), at most 300 episodes, where the paper trains 1,000; the report names this next
# to every number.
name: paper
methods: [dqn, ddqn, ddpg, td3]
seeds: [0, 1, 2]
# The progress reward (20 per metre the cylinder comes nearer the goal) where the paper's reward
# did not train, and only there (docs/training.md, Overlays per condition): the value-based
# methods with failures (DQN so trained reached its early stop at 50 % failures on three of three
# seeds, the paper's reward on none in 300 episodes); every method on 8 robots in the open arena
# (each such run with it stopped early, and DQN's and DDPG's models carried 4 robots better on
# validation seeds); and TD3 on 4 robots in the open arena too (a seed on which TD3 never learned
# 4 robots stopped early with it). DDPG's 4-robot cells keep the paper's reward: trained with
# the progress reward, the same three seeds carried 2 robots worse on validation seeds.
training:
  dqn:  {config: configs/dqn-fast.yaml,  set: {episodes.count: 300},
         conditions: {fail50: {algorithm.progress_reward_per_m: 20}},
         kinds: {8r-open: {algorithm.progress_reward_per_m: 20}}}
  ddqn: {config: configs/ddqn-fast.yaml, set: {episodes.count: 300},
         conditions: {fail50: {algorithm.progress_reward_per_m: 20}},
         kinds: {8r-open: {algorithm.progress_reward_per_m: 20}}}
  ddpg: {config: configs/ddpg-fast.yaml, set: {episodes.count: 300},
         kinds: {8r-open: {algorithm.progress_reward_per_m: 20}}}
  td3:  {config: configs/td3-fast.yaml,  set: {episodes.count: 300},
         conditions: {open: {algorithm.progress_reward_per_m: 20}}}
conditions:
  open: {}
  fail50: {failures: 0.5}
  cyl2: {scenario: cylinders, obstacles: 2}
  # The paper shrinks the opening from the arena's width to 4 m without saying how fast; here
  # by 0.5 m every 15 episodes, to 4 m at episode 180, so that a 300-episode cell still trains
  # 120 episodes at the final opening.
  gate: {scenario: gate, gate_curriculum: true, set: {episodes.gate_curriculum.every_episodes: 15}}
selection: {episodes: 20, every: 2}
test_episodes: 500
test_envs: 64
# Every seed-0 model once more at each of its points, on 100 episodes that no cell's training,
# selection or probe played: the validation stream of run seed 31 (docs/study.md, The held-out
# stream).
holdout: {stream_seed: 31, episodes: 100, seeds: [0]}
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
