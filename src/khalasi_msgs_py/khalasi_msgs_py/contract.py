"""The Khalasi interface contract: the one place that says how the nodes talk.

Every node imports its topic names, message types, QoS profiles, frame ids and
numpy <-> message conversions from here; nothing about the wire format is
written anywhere else.  Only ``common_interfaces`` messages are used (no
custom ``.msg`` build).

Topic names are relative (``odom``, not ``/odom``) so that a node started with
``-r __ns:=/boat1`` talks on ``/boat1/odom``; only ``/clock`` is absolute (one
simulation clock per ROS graph, as rclpy's time source expects).

Units and frames: SI, REP-103 (ENU ``map`` frame, x east, y north, yaw 0 =
east, counter-clockwise positive; body frame ``base_link`` x forward, y left).

Message mappings
----------------
``/clock`` ``rosgraph_msgs/Clock``
    simulation time, published by the thrusters node once per control step
    (``t_k = k * control_dt``); every other node runs with ``use_sim_time``.
``odom`` ``nav_msgs/Odometry``
    ``header.frame_id = "map"``, ``child_frame_id = "base_link"``; pose
    position ``(x, y, 0)`` m, orientation the yaw-only quaternion
    ``(0, 0, sin(yaw/2), cos(yaw/2))`` (chosen so that ``2 atan2(z, w)`` gives
    the yaw back bit-exactly); twist in ``base_link``: ``linear.x`` = surge
    speed through the water (the paper's propulsion-induced velocity u) m/s,
    ``angular.z`` = yaw rate rad/s, all else 0.  The velocity over ground adds
    the current.  Covariances are zero (unknown/simulated).
``flow/measured``, ``flow/true`` ``geometry_msgs/Vector3Stamped``
    ``frame_id = "map"``, ``vector = (u east, v north, 0)`` m/s at the pose of
    the odometry message with the same stamp.  ``flow/measured`` is what the
    flow sensor reports (noise, dropout), one message per odometry stamp:
    ``(NaN, NaN, 0)`` says "no sample for this stamp" (a dropout, or no
    water), so the GPR and the policy act on a lost sample at once instead of
    waiting for it (a lockstep graph with a lossy sensor stays fast and
    deterministic); ``flow/true`` is what the vessel physics
    uses and is ``(NaN, NaN, 0)`` where there is no water (land, a cylinder,
    outside the flow's data), so the thrusters node can end the episode as
    collided / left the domain instead of waiting.  Both are refused above
    ``MAX_FLOW_SPEED`` = 15 m/s (plausibility bound).
``flow/reconstruction`` ``sensor_msgs/Image`` + ``flow/reconstruction/info`` ``nav_msgs/MapMetaData``
    the GPR's agent-centred grid.  Image: encoding ``32FC4``, little-endian,
    channels ``(vx, vy, std vx, std vy)`` m/s, ``frame_id = "map"``; row ``j``
    is ``y = origin.y + (j + 0.5) res`` (rows are y ASCENDING: row 0 is the
    southern edge, so an image viewer shows the grid upside down) and column
    ``i`` is ``x = origin.x + (i + 0.5) res`` (x ascending); the grid is
    axis-aligned with ``map``.  The geometry travels on the companion topic
    ``flow/reconstruction/info``: a MapMetaData published just before every
    image, with ``map_load_time`` equal to the image's ``header.stamp``
    (that is how the two pair up), ``resolution`` (m, float32 on the wire),
    ``width``/``height`` (cells, equal to the image's), and ``origin`` = the
    lower-left CORNER of cell (0, 0) (OccupancyGrid convention), identity
    orientation.  It is reliable + transient-local, so a late joiner gets the
    latest geometry.  :func:`grid_to_msg` / :func:`msg_to_grid` convert and
    :class:`GridPairer` pairs the two streams by stamp in any arrival order.
``goal`` ``geometry_msgs/PoseStamped``
    ``frame_id = "map"``, position ``(x, y, 0)``, identity orientation (a goal
    has no heading).  Latched: always the goal being flown (or the last one).
``goal_pose`` ``geometry_msgs/PoseStamped``
    a goal sent while the graph runs, what RViz's "2D Goal Pose" and
    Foxglove's goal tool publish: ``frame_id = "map"``, position x, y m; the
    orientation and z are ignored.  The vessel node takes it as the next
    episode's goal (from where the boat is, when idle) or as the new goal of
    the episode being flown; ``goal`` then re-publishes it.  The policy node
    takes it directly too: on a real boat nothing else turns it into ``goal``.
``thrust/command`` ``geometry_msgs/Vector3Stamped``
    ``frame_id = "base_link"``, ``vector.x`` = LEFT thrust N, ``vector.y`` =
    RIGHT thrust N, ``vector.z`` = 0; stamped with the odometry stamp it
    answers.  NaN and out-of-range values are allowed on the wire: the
    thrusters node zeroes / clips them and counts them.
``energy`` ``sensor_msgs/JointState`` (a stamped, self-labelled float vector)
    ``name = ["thrust_impulse", "electrical"]``; ``position`` = cumulative
    since the episode start ``[N s, J]``; ``velocity`` = spent during the
    step that ends at ``header.stamp`` ``[N s, J]``; ``effort`` [0, 0] (unused);
    ``frame_id = "base_link"``.  Foxglove plots ``/energy.position[0]``.
``mission/status`` ``diagnostic_msgs/DiagnosticArray`` with one status
    ``name = "khalasi/mission"``, ``message`` = the state (one of
    :data:`MISSION_STATES`), ``level`` OK while running or reached, WARN on a
    failure; ``values`` (in this order): ``state``, ``step`` (control steps
    integrated in this episode), ``episode`` (0-based), ``distance_to_goal``
    (m), ``bad_commands`` (NaN / out-of-range commands sanitised),
    ``missed_commands`` (command timeouts, last command held),
    ``missing_flow`` (true-flow timeouts, last value used), then the fault
    counters :data:`STATUS_FAULT_KEYS`: ``rejected_flow`` (malformed or
    implausible ``flow/true``), ``rejected_commands`` (malformed
    ``thrust/command``), ``ignored_stamps`` (a flow or command not stamped for
    the current step: late, repeated or ahead), ``callback_errors``.  Floats
    are written with ``repr`` so they round-trip exactly.
``diagnostics`` ``diagnostic_msgs/DiagnosticArray``
    one status ``name = "khalasi/<node>"`` per message (flow_sim, gpr,
    policy), ``values`` = that node's fault counters (integers, sorted by
    key), ``level`` WARN once any is non-zero; sent when a counter changes, at
    most every ``diagnostics_period`` wall s, and once at shutdown.  Latched.
    A second status ``khalasi/<node>/links`` (level OK) has, per topic the
    node publishes per pose, how many subscriptions its publisher has matched
    (sent within 0.1 s of a change): the writer's side of a link, which the
    mission runner waits on before it starts the clock owner.

Plausibility bounds: a decoder refuses a finite value no real source sends:
``|(u, v)|`` > :data:`MAX_FLOW_SPEED` (15 m/s) on either flow topic, ``|x|``
or ``|y|`` > :data:`MAX_COORDINATE` (1e7 m) on ``odom`` and ``goal``, surge
> :data:`MAX_SURGE` (100 m/s) or yaw rate > :data:`MAX_YAW_RATE` (100 rad/s)
on ``odom``; stamps before time 0 are refused everywhere.  Two consecutive
poses implying more than :data:`MAX_POSE_SPEED` (50 m/s) over ground are a
jump: the GPR keeps that pose's sample out of its window.
``markers`` ``visualization_msgs/MarkerArray``
    namespaces ``goal`` (cylinder of the goal radius), ``trajectory``
    (line strip), ``flow`` (arrows as a coloured line list); see
    :func:`goal_marker`, :func:`trajectory_marker`, :func:`flow_arrows_marker`.

QoS (see :data:`QOS_STREAM` and friends for the reasoning)
----------------------------------------------------------
* streams (odom, flow, thrust, energy, reconstruction): RELIABLE,
  KEEP_LAST 50, VOLATILE.  In lockstep at most one message per topic is in
  flight per step, so a reliable depth-50 history never overwrites an
  unacknowledged sample: nothing is lost, which determinism needs.
* ``goal``: RELIABLE + TRANSIENT_LOCAL, depth 1 (latched).
* ``mission/status``: RELIABLE + TRANSIENT_LOCAL, depth 50: a 120-step lockstep
  episode runs in under a second, which can be before a late subscriber (the
  mission runner) has matched the thrusters' publisher; latched, it still
  receives the last 50 statuses, the final one included.
* ``flow/reconstruction/info``: RELIABLE + TRANSIENT_LOCAL, depth 50: latched
  for late joiners and lossless per message for pairing.
* ``/clock``: RELIABLE, depth 1, VOLATILE (rclpy's time source subscribes best
  effort, depth 1, which a reliable publisher serves).  A dropped clock tick is
  harmless: in lockstep every node stamps its output with the stamp of the
  input it answers, never with ``now()``, so data alignment never depends on
  /clock; only sim-time timers and logs read it, and they need the latest.
* ``markers``: RELIABLE, KEEP_LAST 10, VOLATILE (visual only).

Every conversion that reads a message validates it and raises
:class:`ContractError` on anything malformed; nodes catch it and log.

This module is the public facade; the code lives in one module per concern:
:mod:`.topics` (topic names, message types, QoS, frames, the topic table),
:mod:`.stamps` (Time <-> ns / s), :mod:`.conversions` (values <-> messages,
grid pairing) and :mod:`.markers` (RViz markers).
"""
from __future__ import annotations

from .conversions import (DIAGNOSTICS_PREFIX, MAX_COORDINATE, MAX_FLOW_SPEED, MAX_POSE_SPEED, MAX_SURGE,
                          MAX_YAW_RATE,
                          STATUS_FAULT_KEYS, faults_to_msg, msg_to_faults, msg_to_links,
                          parse_link_waits)
from .conversions import (ENERGY_NAMES, GRID_CHANNELS, GRID_ENCODING, MISSION_STATES, MISSION_STATUS_NAME,
                          EnergyReport, FlowGrid, GridPairer, MissionStatus, VesselOdometry, clock_to_msg,
                          energy_to_msg, flow_grid_to_msg, flow_to_msg, goal_to_msg, grid_to_msg, msg_to_clock,
                          msg_to_energy, msg_to_flow, msg_to_goal, msg_to_grid, msg_to_odom, msg_to_status,
                          msg_to_thrust, odom_to_msg, quaternion_to_yaw, status_to_msg, thrust_to_msg,
                          yaw_to_quaternion)
from .markers import (MARKER_NS_FLOW, MARKER_NS_GOAL, MARKER_NS_TRAJECTORY, flow_arrows_marker, goal_marker,
                      markers_msg, trajectory_marker)
from .stamps import (NS_PER_S, Stamp, as_time, ns_from_time, seconds_from_time, stamp_ns, step_time,
                     time_from_ns, time_from_seconds)
from .topics import DIAGNOSTICS
from .chart import MAX_CHART_CELLS, chart_to_msg, msg_to_chart
from .topics import MAP
from .conversions import msg_to_goal_pose
from .markers import SPEED_IMAGE_COLORMAP, SPEED_IMAGE_ENCODING, speed_image_msg
from .topics import FLOW_SPEED_IMAGE, THRUSTER_LEFT, THRUSTER_RIGHT
from .topics import GOAL_POSE, QOS_INPUT
from .topics import (BASE_FRAME, CLOCK, ENERGY, FLOW_MEASURED, FLOW_RECONSTRUCTION, FLOW_RECONSTRUCTION_INFO,
                     FLOW_TRUE, GOAL, MAP_FRAME, MARKERS, MISSION_STATUS, ODOM, QOS_CLOCK, QOS_DESCRIPTIONS,
                     QOS_LATCHED, QOS_LATCHED_STREAM, QOS_MARKERS, QOS_NAMES, QOS_STREAM, STREAM_DEPTH,
                     THRUST_COMMAND, TOPIC_SPECS, TOPICS, ContractError, TopicSpec, make_publisher,
                     make_subscription, topic_spec, topic_table_markdown)

__all__ = [
    # errors, frames, topics
    "ContractError", "MAP_FRAME", "BASE_FRAME", "CLOCK", "ODOM", "FLOW_MEASURED", "FLOW_TRUE",
    "FLOW_RECONSTRUCTION", "FLOW_RECONSTRUCTION_INFO", "GOAL", "THRUST_COMMAND", "ENERGY", "MISSION_STATUS",
    "MARKERS", "TopicSpec", "TOPICS", "TOPIC_SPECS", "topic_spec", "make_publisher", "make_subscription",
    "topic_table_markdown",
    # QoS
    "STREAM_DEPTH", "QOS_STREAM", "QOS_LATCHED", "QOS_LATCHED_STREAM", "QOS_CLOCK", "QOS_MARKERS", "QOS_NAMES",
    "QOS_DESCRIPTIONS",
    # time
    "NS_PER_S", "Stamp", "time_from_ns", "ns_from_time", "time_from_seconds", "seconds_from_time", "step_time",
    "as_time", "stamp_ns",
    # conversions
    "yaw_to_quaternion", "quaternion_to_yaw", "clock_to_msg", "msg_to_clock", "VesselOdometry", "odom_to_msg",
    "msg_to_odom", "flow_to_msg", "msg_to_flow", "goal_to_msg", "msg_to_goal", "thrust_to_msg", "msg_to_thrust",
    "ENERGY_NAMES", "EnergyReport", "energy_to_msg", "msg_to_energy", "MISSION_STATES", "MISSION_STATUS_NAME",
    "MissionStatus", "status_to_msg", "msg_to_status", "GRID_ENCODING", "GRID_CHANNELS", "FlowGrid",
    "grid_to_msg", "flow_grid_to_msg", "msg_to_grid", "GridPairer",
    # plausibility bounds, node fault counters
    "MAX_FLOW_SPEED", "MAX_COORDINATE", "MAX_SURGE", "MAX_YAW_RATE", "MAX_POSE_SPEED", "DIAGNOSTICS",
    "DIAGNOSTICS_PREFIX",
    "STATUS_FAULT_KEYS", "faults_to_msg", "msg_to_faults", "msg_to_links", "parse_link_waits",
    # the chart
    "MAP", "MAX_CHART_CELLS", "chart_to_msg", "msg_to_chart",
    # run-time goals
    "GOAL_POSE", "QOS_INPUT", "msg_to_goal_pose",
    # viewers and other simulators / motor drivers
    "FLOW_SPEED_IMAGE", "SPEED_IMAGE_ENCODING", "SPEED_IMAGE_COLORMAP", "speed_image_msg", "THRUSTER_LEFT",
    "THRUSTER_RIGHT",
    # markers
    "MARKER_NS_GOAL", "MARKER_NS_TRAJECTORY", "MARKER_NS_FLOW", "goal_marker", "trajectory_marker",
    "flow_arrows_marker", "markers_msg",
]
