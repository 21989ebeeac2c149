# The shipped Khalasi policy: CPU-budget configuration (see README "Training").
# Curriculum: it starts from the naive run's networks after 140k env steps
# (runs/naive_140k_checkpoint.pt, a copy of runs/naive/checkpoint.pt taken then)
# and goes on under the khalasi reward.  To make that checkpoint on a fresh clone
# (bit-identical to the original, 12 min on one core):
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/naive.yaml \
#       --out runs/naive_stage --total-env-steps 140004
#   cp runs/naive_stage/checkpoint.pt runs/naive_140k_checkpoint.pt
name: khalasi
seed: 0
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
env:
  layout: vertical
  reward: khalasi_linear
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
  max_wall_minutes: 66
  init_from: runs/naive_140k_checkpoint.pt
  threads: 1
