name: khalasi_g995f
seed: 0
flows:
- single_cylinder
- double_cylinder
- oscillating_cylinder
env:
  layout: vertical
  reward: khalasi
  grid_size: 16
  extent: 64.0
  t_limit: 55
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
train:
  total_env_steps: 300000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 20000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 150
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
  init_from: docs/training/khalasi/checkpoint.pt
