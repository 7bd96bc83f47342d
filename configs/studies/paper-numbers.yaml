# The paper's own results, as data: what `tether study` sets beside ours in report.md.
# Source: Bloom, Mukherjee and Pinciroli, "A Study of Reinforcement Learning Algorithms for
# Aggregates of Minimalistic Robots", IROS 2022 — the cylinder-obstacle table and the gate
# results (success %, 500 test episodes each). The scalability heat map and the resilience bars
# are given in the paper as figures; their findings are kept here in the paper's words, not as
# numbers read off a picture.
source: >-
  Bloom, Mukherjee and Pinciroli, "A Study of Reinforcement Learning Algorithms for Aggregates
  of Minimalistic Robots", IROS 2022
findings:
  scalability: >-
    DQN scales poorly (worst at 2 robots); DDQN scales up but not down; DDPG and TD3 are
    robust, with a slight drop at 2 robots.
  resilience: >-
    Policy-based methods are more resilient than value-based ones, more so as failures grow;
    value-based models trained with failures beat those trained without.
  obstacles: >-
    Every method loses success from 2 to 4 obstacles; DDQN, DDPG and TD3 stay above 79 %.
  gate: >-
    With the curriculum every method passes the 4 m gate in about three episodes of four.
# One entry per number: the experiment, the method, the cell's training kind (team size and
# condition, as our cell names have it) and the test point, with the paper's success rate.
# The paper's "DQN-0" / "DQN-2" rows are models trained with 0 / 2 obstacles (4 robots).
success_pct:
  - {experiment: obstacles, method: dqn,  train: 4r-open, test: 4r-cyl2, value: 64.4}
  - {experiment: obstacles, method: dqn,  train: 4r-cyl2, test: 4r-cyl2, value: 73.2}
  - {experiment: obstacles, method: ddqn, train: 4r-open, test: 4r-cyl2, value: 93.6}
  - {experiment: obstacles, method: ddqn, train: 4r-cyl2, test: 4r-cyl2, value: 90.4}
  - {experiment: obstacles, method: ddpg, train: 4r-open, test: 4r-cyl2, value: 90.2}
  - {experiment: obstacles, method: ddpg, train: 4r-cyl2, test: 4r-cyl2, value: 91.4}
  - {experiment: obstacles, method: td3,  train: 4r-open, test: 4r-cyl2, value: 92.4}
  - {experiment: obstacles, method: td3,  train: 4r-cyl2, test: 4r-cyl2, value: 91.0}
  - {experiment: obstacles, method: dqn,  train: 4r-open, test: 4r-cyl4, value: 48.8}
  - {experiment: obstacles, method: dqn,  train: 4r-cyl2, test: 4r-cyl4, value: 56.2}
  - {experiment: obstacles, method: ddqn, train: 4r-open, test: 4r-cyl4, value: 79.8}
  - {experiment: obstacles, method: ddqn, train: 4r-cyl2, test: 4r-cyl4, value: 81.2}
  - {experiment: obstacles, method: ddpg, train: 4r-open, test: 4r-cyl4, value: 83.2}
  - {experiment: obstacles, method: ddpg, train: 4r-cyl2, test: 4r-cyl4, value: 86.4}
  - {experiment: obstacles, method: td3,  train: 4r-open, test: 4r-cyl4, value: 84.0}
  - {experiment: obstacles, method: td3,  train: 4r-cyl2, test: 4r-cyl4, value: 82.0}
  - {experiment: gate, method: dqn,  train: 4r-gate, test: 4r-gate4, value: 72.4}
  - {experiment: gate, method: ddqn, train: 4r-gate, test: 4r-gate4, value: 74.4}
  - {experiment: gate, method: ddpg, train: 4r-gate, test: 4r-gate4, value: 77.0}
  - {experiment: gate, method: td3,  train: 4r-gate, test: 4r-gate4, value: 76.4}
