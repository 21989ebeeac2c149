# Khalasi mission: parameters of every node, one file (ROS 2 params-file format).
#
#   python -m khalasi_bringup mission --flow single_cylinder --seed 0 [--params THIS.yaml]
#
# The mission runner copies this file into the run folder as params.yaml, adds
# what the seed and the policy decide (start pose, goal and start phase from the
# env's own reset; domain bounds from the flow; control step, step limit, goal
# radius, vessel and GPR settings from the policy's training config), and starts
# each node with `python -m <pkg>.node --ros-args --params-file params.yaml`.
# A value written here wins over the derived one (e.g. start_x pins the start),
# so keep the derived keys out of this file unless you mean to override them.
# Keys are /**/<node> so that a block applies to that node in any namespace (a fleet's /boat1/gpr
# too); a bare node name would be ignored under `-r __ns:=/boat1`.

/**/thrusters:
  ros__parameters:
    mode: lockstep              # lockstep (deterministic, as fast as the graph) or realtime
    command_timeout_s: 5.0      # wall s to wait for a step's command / flow before holding the last
    startup_timeout_s: 180.0    # wall s to wait for the graph (a cold cylinder cache takes ~30 s per flow)
    on_end: idle
    markers_every: 10

/**/flow_sim:
  ros__parameters:
    use_sim_time: true
    noise_std: 0.0              # m/s; the env's parity needs the noise-free sensor
    dropout: 0.0
    field_markers_period_s: 20.0  # sim s between two flow-arrow fields on markers (viewers; 0 = never)

/**/gpr:
  ros__parameters:
    use_sim_time: true

/**/policy:
  ros__parameters:
    use_sim_time: true
    policy: khalasi             # shipped name, a .pt file, or go_to_goal / drift
    # input_timeout / measurement_wait (and gpr's measurement_wait) are derived: long in a lockstep graph
    # whose sensor drops nothing, 0.25 s when it can (mission.sensor_waits); a value here wins
    max_age: 1.0
    torch_threads: 1
