# A study for the cluster test of tests/test_study.py: two DDQN cells, so that each of a
# cluster's two worker nodes trains one at once, tested at one point each. One environment per
# simulator: training is then the same bit for bit when a lost node's cell resumes on another
# node, so the result rows of a run that lost a node equal those of one that did not. The
# training outlasts its first checkpoint by a few seconds, for the test to lose the node then.
name: cluster
methods: [ddqn]
training:
  ddqn: {config: configs/ddqn-throughput.yaml, label: ddqn-throughput, set: {episodes.count: 40}}
conditions:
  open: {}
  fail50: {failures: 0.5}
set:
  world.max_ticks: 60
  sims.envs: 1
  training.checkpoint_every_episodes: 8
  training.tensorboard: false
selection: {episodes: 1, last: 1}
test_episodes: 2
test_envs: 2
retries: 0
experiments:
  placement:
    train: [2r-open, 2r-fail50]
    test: [{failures: 0.0}]
