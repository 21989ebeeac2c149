# The shipped Khalasi policy: a residual CNN + SAC policy, CPU-budget configuration (README "Training").
# The executed action is clip(go-to-goal prior at cruise duty 0.35 + actor output): the prior
# already arrives at about A*'s energy, and the actor learns the flow-aware correction under the
# electrical (duty-squared) thrust charge of the `khalasi` reward preset.  One command from scratch:
#   python -m khalasi_policy.train --config src/khalasi_policy/khalasi_policy/configs/khalasi.yaml --out runs/khalasi
# then choose among runs/khalasi/snapshots/ on held-out episodes:
#   python scripts/select_policy.py runs/khalasi/snapshots/policy_*.pt --out runs/select.json
# The shipped file is the 360k-step snapshot (= last.pt with this total), chosen that way among the
# 150k-420k snapshots of the same run continued to 430k (46 min on one core beside another run).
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
  gamma: 0.99
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
train:
  total_env_steps: 360000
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
