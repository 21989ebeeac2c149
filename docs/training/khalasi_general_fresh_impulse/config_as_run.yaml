name: khalasi_general_fresh_impulse
seed: 47
flows:
- single_cylinder
- double_cylinder
- oscillating_cylinder
family:
  train_seeds:
  - 0
  - 5000
  slots: 8
  calm_slots: 2
  wake_slots: 4
  wake_seeds:
  - 0
  - 24
  layout: random
  eval_worlds: 30
  eval_calm: 10
  eval_wakes: 12
env:
  layout: vertical
  reward: khalasi_impulse
  grid_size: 16
  extent: 64.0
  t_limit: 55
  observation:
    chart: true
    time_left: true
    route_clearance: 8.0
sac:
  channels:
  - 16
  - 32
  feature_dim: 64
  hidden: 256
  gamma: 0.995
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
  lr: 0.0003
  residual_floor: 0.0
  shield_speed: 0.4
  shield_gain: 1.0
  prior_avoid: 8.0
  shield_onshore: 4.0
  governor_speed: 0.8
  shield_deadline: 0.5
  shield_deadline_upstream: true
  ahead_only_clearance: 8.0
  shield_upstream_speed: 1.2
  shield_upstream_clearance: 8.0
  prior_crab: 1.2
  prior_crab_upstream: false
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
  init_from: null
