# A fresh lineage for the generalist (docs/generalisation.md, stage 4c): every earlier stage sits at the
# issue's 4 h of one core (scratch + brisk + a 55 min stage), so more steps need a run that starts from
# scratch with what stages 3-4c learned built in from the first step: stage 3's worlds, the shipped thrust
# charge with the time-out penalty, and the chart-aware progress shield.  Resumable: each session runs it
# for at most 55 min (`--resume`), up to 4 h in total.
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse; it competes with khalasi_general_chart_shield under that rule,
# and is shipped only under the same benchmark / Table I / Table II condition.
#   python -m khalasi_policy.train --config NAME --out runs/NAME [--resume]
name: khalasi_general_fresh
seed: 13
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
