# Stage 18 of the generalist (docs/generalisation.md): a new lineage from scratch (no init_from; its own 4 h of one
# core, resumable in pieces with --resume), trained from its first step behind the whole shipped action map (the
# keys below are scripts/shield_policy.py's flags in docs/results.md, key for key) with the route in the observation.
# Stage 16 trained the spent 4e lineage's end behind this map: under the impulse charge its later snapshots cut the
# wakes' vertical crossings by 12-18 % (stage 17), but stage 3's success-first snapshot key picked early ones; stage
# 18's rule selects on the tuning set's impulse with a success floor instead.
# This sibling: khalasi_impulse's linear thrust charge at 1.0 instead of 0.8 (a quarter dearer): behind the map's
# floors the boat cannot hover, so a dearer charge can only move thrust where the floors do not bind.
#   python -m khalasi_policy.train --config khalasi_general_fresh_heavy --out runs/khalasi_general_fresh_heavy [--resume]
name: khalasi_general_fresh_heavy
seed: 53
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
  reward: {thrust_weight: 1.0, failure_penalty: 200.0, timeout_penalty: 200.0}   # khalasi_impulse's charge at 1.0
  grid_size: 16
  extent: 64.0
  t_limit: 55
  observation: {chart: true, time_left: true, route_clearance: 8.0}   # stage 6's chart route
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
  # the shipped action map (scripts/shield_policy.py's flags in docs/results.md), key for key:
  residual_floor: 0.0              # --floor 0
  shield_speed: 0.4                # --speed 0.4
  shield_gain: 1.0                 # --gain 1
  prior_avoid: 8.0                 # --avoid 8
  shield_onshore: 4.0              # --onshore 4
  governor_speed: 0.8              # --governor 0.8
  shield_deadline: 0.5             # --deadline 0.5
  shield_deadline_upstream: true   # --deadline-upstream
  ahead_only_clearance: 8.0        # --ahead-only 8
  shield_upstream_speed: 1.2       # --upstream-speed 1.2
  shield_upstream_clearance: 8.0   # --upstream-clearance 8
  prior_crab: 1.2                  # --crab 1.2
  prior_crab_upstream: false       # --crab-not-upstream
train:
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 30000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 90
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
