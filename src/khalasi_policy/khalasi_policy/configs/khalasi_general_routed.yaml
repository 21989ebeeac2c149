# Stage 7 of the generalist (docs/generalisation.md): stage 5's lineage (1M env steps, 134 of its 240 min) trains
# on under the whole shipped action map, the chart route (8 m) and the governor (0.8 m/s) included: every stage so
# far trained without the route, which stage 6 tuned at test time.  One piece of at most 95 min (lineage 229 of
# 240 min).  Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82
# evaluation episodes, ties to the lower mean impulse; the candidate comparison and the shipping condition are
# stage 7's (docs/generalisation.md).
#   python -m khalasi_policy.train --config khalasi_general_routed --out runs/khalasi_general_routed
name: khalasi_general_routed
seed: 31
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
  observation: {chart: true, time_left: true, route_clearance: 8.0}   # stage 6's chart route, in the loop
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
  governor_speed: 0.8      # m/s: no residual above the prior's duty faster than this made good (stage 6's tuning)
  lr: 0.0003
train:
  init_from: docs/training/khalasi_general_balanced/checkpoint.pt   # stage 5's lineage at its 1M-step end
  total_env_steps: 1000000
  num_envs: 14             # 6 named slots (each wake twice) + the 8 family slots of stage 4e
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 95
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
