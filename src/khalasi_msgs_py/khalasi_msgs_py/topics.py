"""Topic names, message types, QoS profiles and frame ids of the Khalasi contract.

The contract as a whole (every message mapping and the QoS reasoning) is
documented in :mod:`khalasi_msgs_py.contract`; :data:`TOPICS` is the table the
README's topic table is generated from.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray


class ContractError(ValueError):
    """A message does not follow the Khalasi contract (the message says how)."""


# --------------------------------------------------------------------------- frames

MAP_FRAME = "map"
BASE_FRAME = "base_link"

# --------------------------------------------------------------------------- topics

CLOCK = "/clock"
ODOM = "odom"
FLOW_MEASURED = "flow/measured"
FLOW_TRUE = "flow/true"
FLOW_RECONSTRUCTION = "flow/reconstruction"
FLOW_RECONSTRUCTION_INFO = "flow/reconstruction/info"
GOAL = "goal"
GOAL_POSE = "goal_pose"
THRUST_COMMAND = "thrust/command"
ENERGY = "energy"
MISSION_STATUS = "mission/status"
MARKERS = "markers"
DIAGNOSTICS = "diagnostics"
FLOW_SPEED_IMAGE = "flow/reconstruction/speed"
#: one thruster's command in N, VRX's convention (what its Gazebo thruster plugin and many motor drivers take)
THRUSTER_LEFT = "thrusters/left/thrust"
THRUSTER_RIGHT = "thrusters/right/thrust"
MAP = "map"

# --------------------------------------------------------------------------- QoS

STREAM_DEPTH = 50

#: High-rate data streams. RELIABLE so lockstep loses nothing; depth 50 gives
#: realtime mode and recorders slack without blocking the publisher.
QOS_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Latched configuration (a late joiner still gets the last value).
QOS_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Per-message geometry that must also reach late joiners.
QOS_LATCHED_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock: only the newest time matters (data alignment uses message stamps).
QOS_CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Commands from people and tools (RViz's and Foxglove's goal tools publish reliable, volatile).
QOS_INPUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: Visualization.
QOS_MARKERS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

QOS_NAMES = {"stream": QOS_STREAM, "latched": QOS_LATCHED, "latched_stream": QOS_LATCHED_STREAM,
             "clock": QOS_CLOCK, "markers": QOS_MARKERS, "input": QOS_INPUT}
QOS_DESCRIPTIONS = {
    "stream": f"reliable, volatile, depth {STREAM_DEPTH}",
    "latched": "reliable, transient local, depth 1",
    "latched_stream": f"reliable, transient local, depth {STREAM_DEPTH}",
    "clock": "reliable, volatile, depth 1",
    "markers": "reliable, volatile, depth 10",
    "input": "reliable, volatile, depth 10",
}


@dataclass(frozen=True)
class TopicSpec:
    """One row of the contract: everything a publisher or subscriber needs."""

    name: str
    msg_type: type
    qos: str               # key of QOS_NAMES
    frame: str
    content: str
    publisher: str

    @property
    def type_name(self) -> str:
        """``pkg/msg/Type`` as ROS tools spell it."""
        module = self.msg_type.__module__.split(".")[0]
        return f"{module}/msg/{self.msg_type.__name__}"

    @property
    def qos_profile(self) -> QoSProfile:
        return QOS_NAMES[self.qos]


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CLOCK, Clock, "clock", "-",
              "simulation time t_k = k * control_dt (s)", "khalasi_thrusters"),
    TopicSpec(ODOM, Odometry, "stream", f"{MAP_FRAME} -> {BASE_FRAME}",
              "pose x, y (m), yaw (rad); twist in base_link: linear.x surge through water (m/s), "
              "angular.z yaw rate (rad/s)", "khalasi_thrusters"),
    TopicSpec(FLOW_MEASURED, Vector3Stamped, "stream", MAP_FRAME,
              "sensed flow (u east, v north, 0) m/s at the odom pose, odom stamp, one per odom; "
              "(NaN, NaN, 0) = no sample for this stamp (dropout, no water)", "khalasi_flow_sim"),
    TopicSpec(FLOW_TRUE, Vector3Stamped, "stream", MAP_FRAME,
              "true flow (u, v, 0) m/s at the odom pose for the physics; (NaN, NaN, 0) = no water",
              "khalasi_flow_sim"),
    TopicSpec(FLOW_RECONSTRUCTION, Image, "stream", MAP_FRAME,
              "32FC4 (vx, vy, std vx, std vy) m/s; rows y ascending, columns x ascending",
              "khalasi_gpr"),
    TopicSpec(FLOW_RECONSTRUCTION_INFO, MapMetaData, "latched_stream", MAP_FRAME,
              "grid geometry per image: map_load_time = image stamp, resolution (m), width, height, "
              "origin = lower-left corner", "khalasi_gpr"),
    TopicSpec(MAP, OccupancyGrid, "latched", MAP_FRAME,
              "the chart: 0 = navigable water, 100 = no water (land, an obstacle), -1 = unknown (water); "
              "rows y ascending from origin (lower-left corner); outside the grid is not water",
              "khalasi_flow_sim (from the flow's land mask); on a boat khalasi_bringup.chart_node"),
    TopicSpec(GOAL, PoseStamped, "latched", MAP_FRAME,
              "mission goal position x, y (m), identity orientation", "khalasi_thrusters"),
    TopicSpec(GOAL_POSE, PoseStamped, "input", MAP_FRAME,
              "a new goal x, y (m) at run time (RViz / Foxglove goal tool; orientation ignored): the vessel "
              "sim starts the next episode when idle, replaces the goal being flown; the policy flies it",
              "user, khalasi_bringup mission"),
    TopicSpec(THRUST_COMMAND, Vector3Stamped, "stream", BASE_FRAME,
              "thrust in N: x = left, y = right, z = 0; stamped with the odom stamp it answers",
              "khalasi_policy"),
    TopicSpec(ENERGY, JointState, "stream", BASE_FRAME,
              "name [thrust_impulse, electrical]; position = cumulative [N s, J]; "
              "velocity = last step [N s, J]", "khalasi_thrusters"),
    # Latched (depth 50): a short lockstep episode can end before a late subscriber
    # (the mission runner, a monitor) has matched; it still gets the final status.
    TopicSpec(MISSION_STATUS, DiagnosticArray, "latched_stream", "-",
              "status khalasi/mission: state (running, reached, left_domain, collided, timed_out), "
              "step, episode, distance_to_goal, counters", "khalasi_thrusters"),
    # Latched (depth 1 per publisher): a monitor joining late gets each node's latest counters.
    TopicSpec(DIAGNOSTICS, DiagnosticArray, "latched", "-",
              "status khalasi/<node>: fault counters (inputs rejected, callback errors), sent when one "
              "changes (at most every diagnostics_period s); khalasi/<node>/links: matched subscriptions per "
              "published topic", "khalasi_flow_sim, khalasi_gpr, khalasi_policy"),
    TopicSpec(FLOW_SPEED_IMAGE, Image, "stream", MAP_FRAME,
              "the reconstruction's mean speed for image viewers: rgb8, viridis over 0 .. speed_image_max m/s, "
              "north up; same stamp as flow/reconstruction (gpr speed_image:=true)", "khalasi_gpr"),
    TopicSpec(THRUSTER_LEFT, Float64, "stream", "-",
              "left thruster command, N (VRX convention; no header: the same value as thrust/command's x, "
              "sent with it) when the policy's vrx_thrusters:=true", "khalasi_policy"),
    TopicSpec(THRUSTER_RIGHT, Float64, "stream", "-",
              "right thruster command, N, as thrusters/left/thrust", "khalasi_policy"),
    TopicSpec(MARKERS, MarkerArray, "markers", MAP_FRAME,
              "namespaces goal, trajectory, flow (arrows)", "khalasi_thrusters, khalasi_flow_sim"),
)
TOPIC_SPECS = {t.name: t for t in TOPICS}


def topic_spec(name: str) -> TopicSpec:
    try:
        return TOPIC_SPECS[name]
    except KeyError:
        raise ContractError(f"{name!r} is not a contract topic; known: {sorted(TOPIC_SPECS)}") from None


def make_publisher(node, name: str):
    """``node.create_publisher`` with the contract's type and QoS for ``name``."""
    spec = topic_spec(name)
    return node.create_publisher(spec.msg_type, spec.name, spec.qos_profile)


def make_subscription(node, name: str, callback: Callable, depth: int | None = None, **kwargs):
    """``node.create_subscription`` with the contract's type and QoS for ``name``.

    ``depth`` deepens the reader's queue (still compatible: depth is not matched).  A latched
    topic with several writers needs it: our topics are keyless, so a reader's KEEP_LAST queue
    holds the newest ``depth`` samples over all writers together, and the historical samples
    that arrive at once on matching overwrite each other before a busy executor takes them
    (measured: a thrusters node never saw the GPR's diagnostics beside the flow sim's and the
    policy's, on a loaded machine).
    """
    spec = topic_spec(name)
    qos = spec.qos_profile
    if depth is not None:
        qos = QoSProfile(history=qos.history, depth=int(depth), reliability=qos.reliability,
                         durability=qos.durability)
    return node.create_subscription(spec.msg_type, spec.name, callback, qos, **kwargs)


def topic_table_markdown() -> str:
    """The README's topic table, generated from :data:`TOPICS`."""
    rows = ["| Topic | Type | QoS | Frame | Content | Publisher |",
            "|---|---|---|---|---|---|"]
    for t in TOPICS:
        rows.append(f"| `{t.name}` | `{t.type_name}` | {QOS_DESCRIPTIONS[t.qos]} | {t.frame} "
                    f"| {t.content} | {t.publisher} |")
    return "\n".join(rows) + "\n"
