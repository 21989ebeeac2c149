# Stage 5 of the generalist (docs/generalisation.md): a new lineage, from scratch, with everything stages 4-4f
# learned in its action map from the first step (shield 0.4 m/s, floor 0, gain 1, the 8 m chart-aware prior and
# the 4 m onshore floor) and each of the three named wakes in two slots: stage 4f showed the wakes trading
# Table I against each other slot for slot with one or two of twelve each.  The family slots are stage 4e's.
# Resumable (`--resume`), up to 4 h of one core in total, in pieces of at most max_wall_minutes (40 in its first
# session, 2 + 100 in its second: each resume starts with an empty replay buffer, so fewer, longer pieces).
# The second session's checkpoint (142 min) lived in an ignored runs/ that a fresh checkout did not keep, so the
# lineage restarted from scratch in the third: 125 min (~900k env steps on that machine), then the resume
# below (the 115 min left; the 1M-step cap ends it first).
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse.  The candidate is then chosen on stage 4d's 150 tuning episodes
# against the 4e candidate (docs/generalisation.md, stage 5); shipped only under the same condition as every stage.
#   python -m khalasi_policy.train --config NAME --out runs/NAME [--resume]
name: khalasi_general_balanced
seed: 29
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
  reward: khalasi_general     # thrust weight 1.4 (the shipped reward) and the time-out penalty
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
  shield_speed: 0.4        # ... where the velocity made good is below 0.4 m/s (sac.py) ...
  shield_gain: 1.0         # ... and 1 more per m/s of shortfall (stage 4d's tuning)
  prior_avoid: 8.0         # m: the prior steers around charted land this near (stage 4d's tuning)
  shield_onshore: 4.0      # m: the floor holds where the boat is set onto land this near (stage 4e's tuning)
  lr: 0.0003
train:
  total_env_steps: 1000000
  num_envs: 14             # 6 named slots (each wake twice) + the 8 family slots of stage 4e
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 115
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
