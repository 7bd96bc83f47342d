# ddpg on the open arena with 4 robots: the paper's setting (docs/task.md, The learners), 1,000 episodes.
# Hyperparameters are the paper's defaults (learner/td3.py); override them under `algorithm:`.
name: ddpg-open-4
seed: 0
policy: ddpg
message_log: false
episodes:
  count: 1000
  robots: 4
  scenario: open
sims:
  processes: 1
  envs: 1
training:
  updates_per_env_tick: 1.0
  checkpoint_every_episodes: 10
