# Stage 3 of the generalist (docs/generalisation.md): the brisk stage's end checkpoint, under the same reward,
# now also in lattice-Boltzmann wakes behind random islands at random inflow speeds (wake:SEED,
# khalasi_flow_sim.wake_family).  Why: every learned policy so far times out in the named wakes at a quarter
# inflow: a wake in training always flowed at 0.5 m/s, so a wake meant a helping current.  The named
# weak-wake test cases stay out (their cylinders are at W/5, 10 m; the draw refuses that).
# Two runs side by side: this one (4 named slots, lr 3e-4) and khalasi_general_wakes_keep (6 named slots,
# lr 1e-4, to keep Table I, which the brisk stage lost).  At most 70 min of one core each.
# Snapshot rule (fixed before any result of these runs): over both runs, the highest success over all
# evaluation episodes (10 vertical per named wake; 30 held-out family worlds; 10 held-out calm worlds;
# 12 held-out wakes: 82 episodes, more than stage 2's 70), ties to the lower mean impulse.  It is shipped only if it beats the shipped policy on the
# generalisation benchmark without losing Table I (the first 50 vertical episodes per wake, as before).
#   python -m khalasi_flow_sim.wake_family 0 24 --workers 2
#   python -m khalasi_flow_sim.wake_family 1000000 1000012 --workers 2
#   python -m khalasi_policy.train --config khalasi_general_wakes_keep --out runs/khalasi_general_wakes_keep
name: khalasi_general_wakes_keep
seed: 6
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
family:
  train_seeds: [0, 5000]
  slots: 6
  calm_slots: 2
  wake_slots: 3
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
  prior_cruise: 0.35
  prior_gain: 1.0
  lr: 0.0001
train:
  init_from: docs/training/khalasi_general_brisk/checkpoint.pt
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 70
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
