# Stage 3, third run (written after the first two runs' evaluations at 40k and 80k, before any result of this
# one): khalasi_general_wakes with the residual's prior at cruise 0.6 instead of 0.35.  Why: on the 12 held-out
# wakes (random layout, seed 10000) go-to-goal 0.6 reaches 11, go-to-goal 0.35 8 and khalasi_general_wakes at
# 40k 8 (its failures at inflows 0.08-0.23 m/s: time-outs and exits); the learned residual around a 0.35 prior
# still idles in weak water, and a faster prior moves the policy's starting point to the baseline that arrives.
# It replaces khalasi_general_wakes_keep (stopped at ~110k: 0.78 at 40k and 80k, no better on the vertical
# episodes it was meant to keep).  At most 55 min of one core.
# Snapshot rule (fixed before any result of this run): over all three stage-3 runs, the highest success over
# all 82 evaluation episodes (10 vertical per named wake; 30 held-out family worlds; 10 held-out calm worlds;
# 12 held-out wakes), ties to the lower mean impulse.  Shipped only if it beats the shipped policy on the
# generalisation benchmark without losing Table I (the first 50 vertical episodes per wake).
#   python -m khalasi_policy.train --config khalasi_general_wakes_fast --out runs/khalasi_general_wakes_fast
name: khalasi_general_wakes_fast
seed: 7
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
family:
  train_seeds: [0, 5000]
  slots: 8
  calm_slots: 2
  wake_slots: 4
  wake_seeds: [0, 24]
  layout: random
  eval_worlds: 30
  eval_calm: 10
  eval_wakes: 12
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
  prior_cruise: 0.6
  prior_gain: 1.0
  lr: 0.0003
train:
  init_from: docs/training/khalasi_general_brisk/checkpoint.pt
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 55
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
