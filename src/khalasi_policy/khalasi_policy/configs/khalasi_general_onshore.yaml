# Stage 4f of the generalist (docs/generalisation.md): the stage-4e lineage (226k steps, 155 of its 240 min) trained
# on under the action map its candidate is flown with, the 4 m onshore floor included (stage 4e tuned it at test
# time), and with the oscillating wake in two of the four named slots (it had one; the 4e pick's six Table I
# failures were all oscillating-wake collisions; the single wake, 100 % there, gives up its second slot).
# At most 78 min of one core (lineage 233 of 240 min).
# Snapshot rule (fixed before any result of this run; stage 3's): the highest success over all 82 evaluation
# episodes, ties to the lower mean impulse.  The stage's candidate is then chosen on stage 4d's 150 tuning
# episodes against the 4e candidate (docs/generalisation.md, stage 4f); shipped only under the same condition as
# every stage.
#   python -m khalasi_policy.train --config NAME --out runs/NAME
name: khalasi_general_onshore
seed: 23
flows: [oscillating_cylinder, double_cylinder, single_cylinder]   # the 4 named slots: oscillating twice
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
  init_from: docs/training/khalasi_general_full/checkpoint.pt
  total_env_steps: 1000000
  num_envs: 12
  warmup_steps: 12000
  updates_per_vector_step: 2
  eval_every: 40000
  eval_episodes_per_flow: 10
  checkpoint_every: 20000
  max_wall_minutes: 78
  threads: 1
  log_every: 2000
  keep_eval_snapshots: true
