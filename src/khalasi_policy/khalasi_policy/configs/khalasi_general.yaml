# The generalist (issue 17): the shipped policy's stage-2 state widened to a chart channel and the
# time left, trained on the three wakes (vertical, as the paper) and on procedural worlds drawn
# per episode from family:0 .. family:4999 (random layouts): mean currents of any direction and
# strength (still water included), shielded vortices, travelling modes, islands and coasts.
# A time-out is a failure (-200) since the state shows the time left.
# Snapshot rule (fixed before any result): the highest success over the run's evaluation episodes
# (10 vertical per wake, seeds 10000+, and one random-layout episode in each of the 30 held-out
# worlds family:1000000..1000029), ties to the lower mean impulse; the benchmark flows (gyres,
# ocean samples, the wakes' other layouts and slower inflows) never enter training.
#   python -m khalasi_policy.train --config khalasi_general --out runs/khalasi_general
name: khalasi_general
seed: 1
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
family:
  train_seeds: [0, 5000]
  slots: 8
  layout: random
  eval_worlds: 30
env:
  layout: vertical
  reward: khalasi_general   # khalasi's, plus -200 for a time-out
  grid_size: 16
  extent: 64.0
  t_limit: 55
  observation: {chart: true, time_left: true}
sac:
  channels: [16, 32]
  feature_dim: 64
  hidden: 256
  gamma: 0.995
  batch_size: 256
  buffer_size: 300000
  prior_cruise: 0.35
  prior_gain: 1.0
  lr: 0.0001
train:
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  init_from: docs/training/khalasi_stage2/checkpoint.pt
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 75
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
