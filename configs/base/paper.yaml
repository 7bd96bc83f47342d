# The paper's training run, which every method's config extends (docs/task.md, The learners):
# 1,000 episodes of 4 robots on the open arena, one simulator of one environment, one learning
# update per tick, weights saved every 10 episodes. Not a run of its own: it names no policy.
seed: 0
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
