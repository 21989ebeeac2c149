# khalasi_general_calm (same start, worlds, calm slots, evaluation and rule) under the reward khalasi_brisk:
# thrust weight 0.8 instead of 1.4, so the rate-optimal cruise duty is ~0.375 instead of ~0.21.  Why: in the
# calm stage's first evaluations most failures were time-outs (4 of 10 held-out calm worlds, 8 of 30 family
# worlds at 80k steps) where go-to-goal at duty 0.6 reaches 27 of 30 family worlds; the reward's own optimum
# is too slow for the deadline without a helping current (reward.py).  Started from the same scratch
# checkpoint, at most 100 min of one core (lineage ~200 min).
# Snapshot rule (fixed before any result of this run): as khalasi_general_calm's: the highest success over all
# its evaluation episodes (10 vertical per wake; the 30 held-out family worlds; the 10 held-out calm worlds),
# ties to the lower mean impulse.
#   python -m khalasi_policy.train --config khalasi_general_brisk --out runs/khalasi_general_brisk
name: khalasi_general_brisk
seed: 4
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
  max_wall_minutes: 100
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
