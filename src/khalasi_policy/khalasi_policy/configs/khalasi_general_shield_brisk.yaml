# Stage 4b of the generalist (docs/generalisation.md): the progress shield in the training loop.  Stage 4's
# floor run solved the weak wakes (quarter inflow 92-100 % on the 20-episode benchmark) but paid 1.46-1.50x
# the shipped impulse on Table I, and the shipped policy behind a test-time shield (0.4 m/s, floor 0) kept
# Table II nearly (1.00-1.06x) but lost Table I success to collisions (the shield pushed it on where it had
# held back near a cylinder).  Here the shield (0.4 m/s, floor 0) is part of the action map while the policy
# learns, so it learns where the shield will push; with idling out of reach, this run also goes back to the
# shipped policy's heavier thrust charge (khalasi_general: weight 1.4, the shipped reward plus the time-out
# penalty), which stage 2 had to leave because it starved weak water.  Its sibling khalasi_general_shield_brisk
# keeps the brisk reward (0.8), to tell the reward's part from the shield's.  From the brisk checkpoint (as
# stages 3 and 4), at most 55 min of one core each (lineage within the issue's 4 h).
# Snapshot rule (fixed before any result of these runs; stage 3's): over both runs, the highest success
# over all 82 evaluation episodes, ties to the lower mean impulse.  Shipped only if it beats the shipped
# policy on the generalisation benchmark (20 episodes per case) without losing Table I (the first 50 vertical
# episodes per wake, not below 95 / 98 / 97 %) or Table II (impulse not more than 5 % above the shipped
# policy's on the episodes both reached).
#   python -m khalasi_policy.train --config NAME --out runs/NAME
name: khalasi_general_shield_brisk
seed: 10
flows: [single_cylinder, double_cylinder, oscillating_cylinder]
family:
  train_seeds: [0, 5000]
  slots: 8
  calm_slots: 2
  wake_slots: 4
  wake_seeds: [0, 24]
  layout: random
  eval_worlds: 30
  eval_calm: 10
  eval_wakes: 12
env:
  layout: vertical
  reward: khalasi_brisk     # thrust weight 0.8 and the time-out penalty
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
  residual_floor: 0.0      # behind the shield: never below the prior's duty ...
  shield_speed: 0.4        # ... where the velocity made good is below 0.4 m/s (sac.py)
  lr: 0.0003
train:
  init_from: docs/training/khalasi_general_brisk/checkpoint.pt
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 55
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
