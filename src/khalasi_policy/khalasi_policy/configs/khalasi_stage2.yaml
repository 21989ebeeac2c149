# Stage 2 of the shipped Khalasi policy: stage 1's 420k state, trained on at gamma 0.995.
# Why: at gamma 0.99 (a 100-step, 50 s horizon) the -200 for leaving the domain is invisible from
# 500 steps away, while drifting east with the wake earns progress and surfing at no thrust; the
# single cylinder's failures were exactly that (passing below the target and out of the east edge).
# From the repo root:
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi_stage2.yaml --out runs/khalasi_stage2
# Its final (300k) training state is docs/training/khalasi_stage2/checkpoint.pt; stage 3
# (khalasi.yaml) starts from it.
name: khalasi_stage2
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
  gamma: 0.995
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
train:
  total_env_steps: 300000
  num_envs: 12
  warmup_steps: 12000     # collected by the loaded policy (no random warm-up), then updates start
  init_from: docs/training/khalasi_stage1/checkpoint.pt
  updates_per_vector_step: 2
  eval_every: 20000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 150
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
