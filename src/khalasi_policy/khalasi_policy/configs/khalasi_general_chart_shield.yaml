# Stage 4c of the generalist (docs/generalisation.md): stage 4b's run (the progress shield at 0.4 m/s, floor 0,
# in the training loop, the shipped thrust charge 1.4) with a chart-aware shield: it lets go wherever a dry
# cell of the observation's chart lies within sac.shield_clearance of the boat, since stage 4b's double-wake
# losses were cylinder hits where the shield pushed.  The clearance was chosen before any result of this run,
# on 90 vertical episodes at seed 5000 (docs/generalisation.md, stage 4c).  From the brisk checkpoint (as
# stages 3, 4 and 4b), at most 55 min of one core (lineage within the issue's 4 h).
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse.  Shipped only if it beats the shipped policy on the generalisation
# benchmark (20 episodes per case) without losing Table I (the first 50 vertical episodes per wake, not below
# 95 / 98 / 97 %) or Table II (impulse not more than 5 % above the shipped policy's on the episodes both reached).
#   python -m khalasi_policy.train --config NAME --out runs/NAME
name: khalasi_general_chart_shield
seed: 11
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
  shield_speed: 0.4        # ... where the velocity made good is below 0.4 m/s (sac.py) ...
  shield_clearance: 16.0   # ... and no dry chart cell lies within this many metres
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
