# Stage 2 of the generalist from scratch: khalasi_general_scratch's networks and optimisers at its last
# checkpoint (326k env steps, ~100 min of one core), trained on for at most 130 min more (the lineage then
# stays within the issue's 4 h of one core) with calm worlds added: 3 of the 8 family slots draw
# family:SEED:calm (the same worlds at a peak of 0-0.3 m/s, 30 % exactly still), because 15 % still water
# was not enough to unlearn the crab angle (still water 3/10 at 68 deg off the bearing, docs/generalisation.md).
# Snapshot rule (fixed before any result of this run): the highest success over all its evaluation episodes
# (10 vertical per wake, seeds 10000+; one random-layout episode in each of the 30 held-out worlds
# family:1000000..1000029 and in each of the 10 held-out calm worlds family:1500000..1500009:calm), ties to
# the lower mean impulse.  The benchmark flows (gyres, ocean samples, the wakes' other layouts and slower
# inflows) never enter training.
#   python -m khalasi_policy.train --config khalasi_general_calm --out runs/khalasi_general_calm
name: khalasi_general_calm
seed: 3
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
family:
  train_seeds: [0, 5000]
  slots: 8
  calm_slots: 3
  layout: random
  eval_worlds: 30
  eval_calm: 10
env:
  layout: vertical
  reward: khalasi_general   # khalasi's, plus -200 for a time-out
  grid_size: 16
  extent: 64.0
  t_limit: 55
  observation: {chart: true, time_left: true}
sac:
  channels: [16, 32]
  feature_dim: 64
  hidden: 256
  gamma: 0.995
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
  lr: 0.0003
train:
  init_from: docs/training/khalasi_general_scratch/checkpoint.pt
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 130
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
