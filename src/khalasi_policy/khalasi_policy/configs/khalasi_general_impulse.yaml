# Stage 16 of the generalist (docs/generalisation.md): khalasi_general_mapped's sibling (the stage-4e lineage's end,
# 226k steps, 155 of its 240 min, trained on under the whole shipped action map) with one change, the reward: the
# thrust charge is linear in thrust (reward.py's khalasi_impulse), the quantity every table reports.  Summed over
# an arrived episode the progress term is the start's distance whatever the path, so the undiscounted return then
# ranks arrivals by their thrust impulse (besides the small surf and jitter terms); the duty-squared charge (khalasi_general) ranks them by electrical
# energy, which favours slow thrust even where a current against the goal makes slow legs dear in impulse.
# Weight 0.8: the charge per episode at the 4e run's end impulse (~1990 N s) is about its electrical charge (-165).
# At most 80 min of one core (lineage 235 of 240 min, a sibling of khalasi_general_mapped and stage 4f's run).
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse.  The candidate comparison and the shipping condition are stage 16's
# (docs/generalisation.md).
#   python -m khalasi_policy.train --config khalasi_general_impulse --out runs/khalasi_general_impulse
name: khalasi_general_impulse
seed: 43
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
  reward: khalasi_impulse     # the thrust charge linear in thrust (the reported impulse), weight 0.8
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
  init_from: docs/training/khalasi_general_full/checkpoint.pt   # the 4e run's end (226k env steps)
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 30000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 80
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
