# khalasi_general_brisk with gamma 0.998 instead of 0.995: at 0.995 the -200 time-out penalty is worth less than
# 0.5 % of itself 1000 steps ahead (0.995^1000 = 0.007), so the critic sees the deadline only in an episode's last
# ~100 s; 0.998 sees ~250 s ahead.  Same start (the scratch run's 326k checkpoint), worlds, evaluation and rule;
# started after khalasi_general_calm was stopped at 177k steps (its evaluations fell from 0.81 to 0.70), at most
# 75 min of one core (lineage ~175 min).
# Snapshot rule (fixed before any result of this run): as khalasi_general_calm's and _brisk's: the highest
# success over all its evaluation episodes (10 vertical per wake; 30 held-out family worlds; 10 held-out calm
# worlds), ties to the lower mean impulse; the candidate is the highest key across the three stage-2 runs.
#   python -m khalasi_policy.train --config khalasi_general_brisk_far --out runs/khalasi_general_brisk_far
name: khalasi_general_brisk_far
seed: 5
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
  reward: khalasi_brisk     # khalasi_general at thrust weight 0.8 (reward.py)
  grid_size: 16
  extent: 64.0
  t_limit: 55
  observation: {chart: true, time_left: true}
sac:
  channels: [16, 32]
  feature_dim: 64
  hidden: 256
  gamma: 0.998   # a horizon of ~500 steps (250 s) instead of ~200 (100 s)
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
  max_wall_minutes: 75
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
