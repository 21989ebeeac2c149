# The naive-RL baseline: khalasi_stage1.yaml (the same residual CNN + SAC policy, go-to-goal
# prior at cruise 0.35, gamma 0.99, less budget; no fine-tuning stages) under the naive reward:
# no thrust penalty, no surfing reward.  One command from scratch:
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/naive.yaml --out runs/naive
# The shipped file is the 120k-step policy (= last.pt with this total): the run's best.pt (best
# evaluation success, then energy) of the same run continued to 200k (15 min on one core).
name: naive
seed: 0
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
env:
  layout: vertical
  reward: naive         # no thrust penalty, no surfing reward; failure -50
  grid_size: 16
  extent: 64.0
  t_limit: 55
sac:
  channels: [16, 32]
  feature_dim: 64
  hidden: 256
  gamma: 0.99
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
train:
  total_env_steps: 120000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 30000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 150
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
