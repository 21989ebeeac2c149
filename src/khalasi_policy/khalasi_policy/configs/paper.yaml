# The paper-faithful configuration, for a GPU: 64 x 64 GPR grid, the paper's
# literal reward and action map, 2e6 steps.
name: paper
seed: 0
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
env:
  layout: vertical
  reward: paper
  grid_size: 64
  extent: 64.0
  t_limit: 55
sac:
  channels: [32, 64, 64]
  feature_dim: 128
  hidden: 256
  gamma: 0.99
  batch_size: 256
  buffer_size: 1000000
train:
  total_env_steps: 2000000
  num_envs: 24
  warmup_steps: 20000
  updates_per_vector_step: 24
  eval_every: 100000
  eval_episodes_per_flow: 20
  checkpoint_every: 50000
  max_wall_minutes: 0
  threads: 4
