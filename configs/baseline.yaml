# The hand-written controller carries the cylinder on the open
# arena, over the real pipeline (one learner, two simulator processes of two environments each).
name: baseline-open
seed: 0
policy: baseline
message_log: true
episodes:
  count: 8
  robots: 4
  scenario: open
sims:
  processes: 2
  envs: 2
