# Stage 4d of the generalist (docs/generalisation.md): stage 4b's run (the progress shield at 0.4 m/s, floor 0,
# in the training loop, the shipped thrust charge with the time-out penalty) with the chart-aware prior
# (sac.prior_avoid: within 8 m of charted land toward the goal the go-to-goal prior steers around it;
# the radius chosen by stage 4d's tuning rule on episodes disjoint from Table I and the training evaluation).
# Stage 4b's Table I losses were collisions with upstream cylinders at full way on, with the shield rarely
# active.  From the brisk checkpoint (as stages 3-4c), at most 55 min of one core (lineage within 4 h).
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse.  Shipped only if it beats the shipped policy on the generalisation
# benchmark (20 episodes per case) without losing Table I (the first 50 vertical episodes per wake, not below 95 / 98 / 97 %) or Table II
# (impulse not more than 5 % above the shipped policy's on the episodes both reached).
#   python -m khalasi_policy.train --config NAME --out runs/NAME
name: khalasi_general_avoid
seed: 17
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
  reward: khalasi_general     # thrust weight 1.4 (the shipped reward) and the time-out penalty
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
  residual_floor: 0.0      # behind the shield: never below the prior's duty ...
  shield_speed: 0.4        # ... where the velocity made good is below 0.4 m/s (sac.py)
  prior_avoid: 8.0         # m: the prior steers around charted land this near (stage 4d's tuning)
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
