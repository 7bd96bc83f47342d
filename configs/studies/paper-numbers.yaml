# The paper's own results, as data: what `tether study` sets beside ours in report.md.
# Source: Bloom, Mukherjee and Pinciroli, "A Study of Reinforcement Learning Algorithms for
# Aggregates of Minimalistic Robots", IROS 2022 — the cylinder-obstacle table and the gate
# results (success %, 500 test episodes each), its findings and its setting. The scalability
# heat map and the resilience bars are given in the paper as figures; their findings are kept
# here in words, not as numbers read off a picture.
source: >-
  Bloom, Mukherjee and Pinciroli, "A Study of Reinforcement Learning Algorithms for Aggregates
  of Minimalistic Robots", IROS 2022
# The paper's findings, one claim a line, each with the id of the test tether.study.findings
# runs on our results (an id it does not know reads "not testable"). In the paper's words where
# `quote` is set, otherwise its finding summed up.
findings:
  - {id: dqn_scales_poorly, experiment: scalability,
     paper: "DQN scales poorly: its models do worst with 2 robots."}
  - {id: ddqn_scales_up_not_down, experiment: scalability,
     paper: "DDQN scales up to larger teams but not down to smaller ones."}
  - {id: policy_robust_to_team_size, experiment: scalability,
     paper: "DDPG and TD3 are robust to the team size, with a slight drop at 2 robots."}
  - {id: policy_more_resilient, experiment: resilience,
     paper: "Policy-based methods are more resilient than value-based ones, more so as failures grow."}
  - {id: value_trained_with_failures_better, experiment: resilience,
     paper: "Value-based models trained with failures beat those trained without."}
  - {id: fewer_obstacles_easier, experiment: obstacles,
     paper: "Every method loses success from 2 to 4 obstacles."}
  - {id: paths_above_below_differ, experiment: obstacles,
     paper: "The methods differ in whether their paths pass above or below the obstacles."}
  - {id: policy_paths_smoother, experiment: obstacles,
     paper: "The policy-based methods move more smoothly than the value-based ones."}
  - {id: gate_like_paper, experiment: gate,
     paper: "With the curriculum every method passes the 4 m gate in about three episodes of four."}
  - {id: value_stop_at_gate_midpoint, experiment: gate,
     paper: "The value-based methods tend to stop at the gate's midpoint (their failure mode)."}
# The paper's training and test setting, from its text, beside the config keys that set ours
# (tether.study.paper_diff draws the report's "How this study differs from the paper" from it).
# paper: what its text says (in its words where `quote` is true); paper_value: that setting as
# the value of our keys, where it is one; same: false where the paper's mechanism is another
# than ours, so no value compares; methods / scenario: the cells the line is about; note: ours.
# Keys: a cell's resolved config (results.json run_config), `study.` the study file, `derived.`
# a number computed from a cell's config, `provenance.` results.json's provenance.
setting:
  - topic: training episodes
    paper: 1,000 training episodes
    keys: [episodes.count, training.stop_when]
    paper_value: {episodes.count: 1000, training.stop_when: null}
  - topic: learning updates per tick
    paper: one learning update per simulation tick
    keys: [training.updates_per_env_tick, sims.envs]
    paper_value: {training.updates_per_env_tick: 1.0}
  - topic: value-based network
    methods: [dqn, ddqn]
    paper: 31 → 64 → 128 → 9, ReLU
    keys: [algorithm.hidden_sizes]
    paper_value: {algorithm.hidden_sizes: [64, 128]}
  - topic: policy-based networks
    methods: [ddpg, td3]
    paper: actor 31 → 400 → 300 → 2 (tanh), critic (31 + 2) → 400 → 300 → 1
    keys: [algorithm.actor_hidden_sizes, algorithm.critic_hidden_sizes]
    paper_value: {algorithm.actor_hidden_sizes: [400, 300], algorithm.critic_hidden_sizes: [400, 300]}
  - topic: learning rate
    methods: [dqn, ddqn]
    paper: Adam, learning rate 1e-4
    keys: [algorithm.learning_rate]
    paper_value: {algorithm.learning_rate: 1.0e-4}
  - topic: learning rates (actor, critic)
    methods: [ddpg, td3]
    paper: Adam, learning rate 1e-4
    keys: [algorithm.learning_rates]
    paper_value: {algorithm.learning_rates: [1.0e-4, 1.0e-4]}
  - topic: discount
    paper: γ 0.99997
    keys: [algorithm.gamma, algorithm.n_step, algorithm.reward_scale]
    paper_value: {algorithm.gamma: 0.99997}
  - topic: reward
    paper: per robot and tick, −2 + cos(angle between the cylinder-to-goal vector and the cylinder's move) − mean of the 24 proximity readings
    keys: [algorithm.progress_reward_per_m, algorithm.progress_around_walls]
    paper_value: {algorithm.progress_reward_per_m: 0.0, algorithm.progress_around_walls: false}
    note: "above 0, the learner adds that much per metre the cylinder came nearer the goal to every reward it learns from (the recorded returns stay the paper's)"
  - topic: replay memory and batch
    paper: replay memory 1,000,000, batch 100
    keys: [algorithm.replay_capacity, algorithm.batch_size]
    paper_value: {algorithm.replay_capacity: 1000000, algorithm.batch_size: 100}
  - topic: exploration
    methods: [dqn, ddqn]
    paper: ε-greedy, ε from 1.0 down by 1e-6 per learning step to 0.01
    keys: [algorithm.epsilon_start, algorithm.epsilon_decay_per_step, algorithm.epsilon_end,
           derived.epsilon_decay_per_tick]
    paper_value: {algorithm.epsilon_start: 1.0, algorithm.epsilon_decay_per_step: 1.0e-6,
                  algorithm.epsilon_end: 0.01}
  - topic: exploration
    methods: [ddpg, td3]
    paper: ε-greedy, ε from 1.0 down by 1e-6 per learning step to 0.01
    keys: [algorithm.exploration_noise]
    same: false
    note: Gaussian acting noise of this standard deviation (in actor units), no ε
  - topic: target network
    methods: [dqn, ddqn]
    paper: updated every 1,000 learning iterations
    quote: true
    keys: [algorithm.target_update_interval, derived.target_update_ticks]
    paper_value: {algorithm.target_update_interval: 1000, derived.target_update_ticks: 1000}
    note: "counted in learning steps: at the paper's one update per tick, 1,000 steps are 1,000 ticks; with fewer updates per tick, more ticks"
  - topic: target network
    methods: [ddpg, td3]
    paper: updated every 1,000 learning iterations
    quote: true
    keys: [algorithm.tau]
    same: false
    note: moved a step τ towards the online networks after every learning step (Polyak), no copies
  - topic: greedy actions
    keys: [algorithm.greedy_ensemble]
    note: above 1, greedy actions average the live network and its last checkpoints
  - topic: checkpoints
    paper: weights saved every 10 episodes
    keys: [training.checkpoint_every_episodes]
    paper_value: {training.checkpoint_every_episodes: 10}
  - topic: selection
    paper: the best checkpoint by validation success
    keys: [study.selection.episodes, study.selection.every, study.selection.last]
    note: the paper gives no number of validation episodes
  - topic: test
    paper: 500 test episodes
    keys: [study.test_episodes]
    paper_value: {study.test_episodes: 500}
  - topic: training seeds
    keys: [study.seeds]
  - topic: gate curriculum
    scenario: gate
    paper: start with the gate opening equal to the width of the environment … progressively shorten
    quote: true
    keys: [episodes.gate_curriculum.start_m, episodes.gate_curriculum.step_m,
           episodes.gate_curriculum.every_episodes, episodes.gate_curriculum.end_m,
           episodes.gate_curriculum.narrow_on_success, episodes.gate_curriculum.success_window]
    note: the paper shortens it to four cylinder diameters and gives no schedule; this one is ours
      (narrow_on_success 0 narrows every every_episodes; above 0, once that share of the last
      success_window episodes succeeded)
  - topic: simulator
    keys: [provenance.versions.box2d]
    note: tether's own Box2D simulator (sim_server)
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
