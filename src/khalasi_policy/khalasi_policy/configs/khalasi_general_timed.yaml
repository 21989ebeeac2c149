# Stage 4 of the generalist (docs/generalisation.md): the brisk stage's end checkpoint again (as stage 3),
# the stage-3 worlds (4 named, 2 family, 2 calm, 4 training-wake slots), and a per-step time charge.
# Why: stage 3's policies still idle in weak water (the named wakes at a quarter inflow: 0 %, time-outs;
# still water 4 of 10 for the fast run).  A cylinder hit costs 200 at once, a time-out 200 discounted by
# gamma^(steps left) to nearly nothing, so hovering looks safe.  Reward khalasi_timed = khalasi_brisk plus
# 0.1 per step (reward.py).  Two runs side by side: this one (time charge only) and khalasi_general_floor
# (time charge and a floor of -0.15 on the residual, so the executed duty never falls more than 0.15 below
# the prior's).  At most 55 min of one core each: the lineage (scratch ~100 min + brisk ~85 min + 55 min)
# stays within the issue's 4 h of one core.
# Snapshot rule (fixed before any result of these runs; stage 3's): over both runs, the highest success
# over all 82 evaluation episodes (10 vertical per named wake; 30 held-out family worlds; 10 held-out calm
# worlds; 12 held-out wakes), ties to the lower mean impulse.  It is shipped only if it beats the shipped
# policy on the generalisation benchmark (20 episodes per case) without losing Table I (the first 50
# vertical episodes per wake, success not below 95 / 98 / 97 %) or Table II (impulse not more than 5 %
# above the shipped policy's on the episodes both reached).
#   python -m khalasi_flow_sim.wake_family 0 24 --workers 2
#   python -m khalasi_flow_sim.wake_family 1000000 1000012 --workers 2
#   python -m khalasi_policy.train --config khalasi_general_timed --out runs/khalasi_general_timed
name: khalasi_general_timed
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
  reward: khalasi_timed     # khalasi_brisk plus a time charge of 0.1 per step (reward.py)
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
