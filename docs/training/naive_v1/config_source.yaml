# The naive-RL baseline: as khalasi.yaml without thrust penalty and surfing reward (see README "Training").
name: naive
seed: 0
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
env:
  layout: vertical
  reward: naive
  grid_size: 16        # GPR sampled at 4 m cells over 64 m (the map is smooth at l ~ 9.5 m)
  extent: 64.0
  t_limit: 55
sac:
  channels: [16, 32]
  feature_dim: 64
  hidden: 256
  gamma: 0.99
  batch_size: 256
  buffer_size: 300000
train:
  total_env_steps: 1500000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 50000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 120
  threads: 1
