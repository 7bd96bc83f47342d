# What the four fast settings (configs/*-fast.yaml) share over the paper's run: throughput mode
# at one learning update per 4 environment ticks, a short horizon (gamma 0.99), greedy actions
# from the mean of the last five checkpoints' networks (training unchanged), and training until
# a checkpoint validates at 95 % (46 of 48); key by key in docs/training.md. Names no policy.
extends: paper.yaml
algorithm:
  gamma: 0.99
  greedy_ensemble: 5
training:
  updates_per_env_tick: 0.25
  stop_when: {validation_success: 0.95, validation_episodes: 48, training_success: 0.5}
