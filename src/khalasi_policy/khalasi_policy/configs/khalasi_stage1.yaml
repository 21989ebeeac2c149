# Stage 1 of the shipped Khalasi policy (README "Training"): a residual CNN + SAC policy from scratch.
# The executed action is clip(go-to-goal prior at cruise duty 0.35 + actor output): the prior
# already arrives at about A*'s energy, and the actor learns the flow-aware correction under the
# electrical (duty-squared) thrust charge of the `khalasi` reward preset.  From the repo root:
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi_stage1.yaml --out runs/khalasi_stage1
# Its 420k training state is docs/training/khalasi_stage1/checkpoint.pt (that run was configured for
# 360k and resumed to 430k; its 360k snapshot was the shipped policy before, kept as khalasi_v2.pt).
# Stage 2 (khalasi_stage2.yaml) starts from that checkpoint.
name: khalasi_stage1
seed: 0
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
env:
  layout: vertical
  reward: khalasi       # electrical (duty^2) thrust charge, weight 1.4; failure -200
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
  total_env_steps: 420000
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
