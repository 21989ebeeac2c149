# The shipped Khalasi policy, stage 3: stage 2's 300k state, 120k steps more at gamma 0.995 and a
# learning rate of 1e-4 (from 3e-4), so that success stops swinging between snapshots. The shipped
# file is this run's 120k snapshot (its end), chosen by a rule fixed beforehand over held-out
# episodes (docs/training/khalasi/selection.txt).  The three stages from the repo root:
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi_stage1.yaml --out runs/khalasi_stage1
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi_stage2.yaml --out runs/khalasi_stage2
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi.yaml --out runs/khalasi
# (stages 2 and 3 read the committed checkpoints of the stage before; point init_from at your own
# runs/<stage>/checkpoint.pt to chain your runs instead).  About 45 + 46 + 18 min on one core (two runs side by side).
name: khalasi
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
  lr: 0.0001               # from 3e-4 in stages 1-2; the config's rate wins over the loaded Adam state
train:
  total_env_steps: 120000
  num_envs: 12
  warmup_steps: 12000     # collected by the loaded policy (no random warm-up), then updates start
  init_from: docs/training/khalasi_stage2/checkpoint.pt
  updates_per_vector_step: 2
  eval_every: 20000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 150
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
