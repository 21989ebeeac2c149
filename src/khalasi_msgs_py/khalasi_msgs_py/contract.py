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
    flow sensor reports (noise, dropout: a dropped sample is simply not
    published) and is never NaN; ``flow/true`` is what the vessel physics
    uses and is ``(NaN, NaN, 0)`` where there is no water (land, a cylinder,
    outside the flow's data), so the thrusters node can end the episode as
    collided / left the domain instead of waiting.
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
    has no heading).  Latched.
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
    ``missing_flow`` (true-flow timeouts, last value used).  Floats are
    written with ``repr`` so they round-trip exactly.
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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence, Union

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Quaternion, Vector3Stamped
from nav_msgs.msg import MapMetaData, Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray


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
THRUST_COMMAND = "thrust/command"
ENERGY = "energy"
MISSION_STATUS = "mission/status"
MARKERS = "markers"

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
#: Visualization.
QOS_MARKERS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

QOS_NAMES = {"stream": QOS_STREAM, "latched": QOS_LATCHED, "latched_stream": QOS_LATCHED_STREAM,
             "clock": QOS_CLOCK, "markers": QOS_MARKERS}
QOS_DESCRIPTIONS = {
    "stream": f"reliable, volatile, depth {STREAM_DEPTH}",
    "latched": "reliable, transient local, depth 1",
    "latched_stream": f"reliable, transient local, depth {STREAM_DEPTH}",
    "clock": "reliable, volatile, depth 1",
    "markers": "reliable, volatile, depth 10",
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
              "sensed flow (u east, v north, 0) m/s at the odom pose, odom stamp; never NaN, "
              "dropouts not published", "khalasi_flow_sim"),
    TopicSpec(FLOW_TRUE, Vector3Stamped, "stream", MAP_FRAME,
              "true flow (u, v, 0) m/s at the odom pose for the physics; (NaN, NaN, 0) = no water",
              "khalasi_flow_sim"),
    TopicSpec(FLOW_RECONSTRUCTION, Image, "stream", MAP_FRAME,
              "32FC4 (vx, vy, std vx, std vy) m/s; rows y ascending, columns x ascending",
              "khalasi_gpr"),
    TopicSpec(FLOW_RECONSTRUCTION_INFO, MapMetaData, "latched_stream", MAP_FRAME,
              "grid geometry per image: map_load_time = image stamp, resolution (m), width, height, "
              "origin = lower-left corner", "khalasi_gpr"),
    TopicSpec(GOAL, PoseStamped, "latched", MAP_FRAME,
              "mission goal position x, y (m), identity orientation", "khalasi_thrusters"),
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


def make_subscription(node, name: str, callback: Callable, **kwargs):
    """``node.create_subscription`` with the contract's type and QoS for ``name``."""
    spec = topic_spec(name)
    return node.create_subscription(spec.msg_type, spec.name, callback, spec.qos_profile, **kwargs)


def topic_table_markdown() -> str:
    """The README's topic table, generated from :data:`TOPICS`."""
    rows = ["| Topic | Type | QoS | Frame | Content | Publisher |",
            "|---|---|---|---|---|---|"]
    for t in TOPICS:
        rows.append(f"| `{t.name}` | `{t.type_name}` | {QOS_DESCRIPTIONS[t.qos]} | {t.frame} "
                    f"| {t.content} | {t.publisher} |")
    return "\n".join(rows) + "\n"


# --------------------------------------------------------------------------- time

NS_PER_S = 1_000_000_000
_MAX_SEC = 2**31 - 1

Stamp = Union[float, int, Time]


def time_from_ns(ns: int) -> Time:
    """builtin_interfaces/Time for an integer number of nanoseconds (>= 0)."""
    ns = int(ns)
    if ns < 0 or ns // NS_PER_S > _MAX_SEC:
        raise ContractError(f"time {ns} ns is outside builtin_interfaces/Time's range")
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def ns_from_time(t: Time) -> int:
    """Integer nanoseconds of a Time (exact; use it to compare stamps)."""
    if not (0 <= t.nanosec < NS_PER_S):
        raise ContractError(f"Time.nanosec must be in [0, 1e9), got {t.nanosec}")
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def time_from_seconds(t: float) -> Time:
    """Float seconds -> Time, rounded to the nearest nanosecond.

    Exact for every multiple of 0.5 s (and any time whose fractional part is a
    whole number of nanoseconds representable in float64), so
    ``seconds_from_time(time_from_seconds(k * 0.5)) == k * 0.5``.
    """
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ContractError(f"time must be finite and >= 0 s, got {t}")
    sec = math.floor(t)
    nsec = round((t - sec) * NS_PER_S)
    if nsec >= NS_PER_S:
        sec, nsec = sec + 1, nsec - NS_PER_S
    if sec > _MAX_SEC:
        raise ContractError(f"time {t} s is outside builtin_interfaces/Time's range")
    return Time(sec=int(sec), nanosec=int(nsec))


def seconds_from_time(t: Time) -> float:
    """Time -> float seconds (``sec + nanosec / 1e9``, exact for half seconds)."""
    ns_from_time(t)  # validates nanosec
    return t.sec + t.nanosec / NS_PER_S


def step_time(k: int, dt: float) -> Time:
    """The stamp of control step ``k``: ``t_k = k * dt`` computed in integer ns."""
    dt_ns = round(float(dt) * NS_PER_S)
    if dt_ns <= 0 or k < 0:
        raise ContractError(f"step_time needs k >= 0 and dt > 0, got k={k}, dt={dt}")
    return time_from_ns(int(k) * dt_ns)


def as_time(stamp: Stamp) -> Time:
    """Accept a Time message or float seconds."""
    if isinstance(stamp, Time):
        ns_from_time(stamp)
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    return time_from_seconds(stamp)


def stamp_ns(msg) -> int:
    """Integer-nanosecond stamp of any message with a header."""
    return ns_from_time(msg.header.stamp)


# --------------------------------------------------------------------------- helpers

def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ContractError(f"{name}: non-finite value {v}")


def _check_frame(what: str, got: str, expected: str | None) -> None:
    if expected is not None and got != expected:
        raise ContractError(f"{what}: frame_id must be {expected!r}, got {got!r}")


def _float(v, name: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ContractError(f"{name}: {v!r} is not a number") from None


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Yaw-only quaternion whose :func:`quaternion_to_yaw` is ``yaw`` bit-exactly.

    ``(0, 0, sin(yaw/2), cos(yaw/2))`` decodes back to within one ulp; the
    encoder nudges z and w by a few ulps (unit norm to 3e-16) until the
    decode is exact.  ``yaw`` is first wrapped to [-pi, pi].
    """
    yaw = float(yaw)
    _finite("yaw", yaw)
    if not -math.pi <= yaw <= math.pi:
        yaw = math.remainder(yaw, 2 * math.pi)
    z = math.sin(0.5 * yaw)
    w = math.cos(0.5 * yaw)
    for dz in (0, 1, -1, 2, -2, 3, -3):
        zz = z + dz * math.ulp(z) if z != 0.0 else z
        for dw in (0, 1, -1, 2, -2):
            ww = w + dw * math.ulp(w)
            if 2.0 * math.atan2(zz, ww) == yaw:
                return Quaternion(x=0.0, y=0.0, z=zz, w=ww)
    return Quaternion(x=0.0, y=0.0, z=z, w=w)


def quaternion_to_yaw(q: Quaternion, tol: float = 1e-6) -> float:
    """Yaw of a yaw-only unit quaternion; anything else is a ContractError."""
    _finite("orientation", q.x, q.y, q.z, q.w)
    if abs(q.x) > tol or abs(q.y) > tol:
        raise ContractError(f"orientation must be yaw-only (x = y = 0), got x={q.x}, y={q.y}")
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(norm - 1.0) > tol:
        raise ContractError(f"orientation quaternion must be unit, |q| = {norm}")
    z, w = (q.z, q.w) if q.w >= 0 else (-q.z, -q.w)
    return 2.0 * math.atan2(z, w)


def _identity(q: Quaternion, what: str, tol: float = 1e-9) -> None:
    _finite(what, q.x, q.y, q.z, q.w)
    if abs(q.x) > tol or abs(q.y) > tol or abs(q.z) > tol or abs(abs(q.w) - 1.0) > tol:
        raise ContractError(f"{what}: orientation must be identity, got ({q.x}, {q.y}, {q.z}, {q.w})")


# --------------------------------------------------------------------------- clock

def clock_to_msg(stamp: Stamp) -> Clock:
    return Clock(clock=as_time(stamp))


def msg_to_clock(msg: Clock) -> float:
    return seconds_from_time(msg.clock)


# --------------------------------------------------------------------------- odometry

@dataclass(frozen=True)
class VesselOdometry:
    """What ``odom`` carries, in plain floats (stamp in integer ns)."""

    stamp_ns: int
    x: float
    y: float
    yaw: float
    surge: float = 0.0
    yaw_rate: float = 0.0

    @property
    def t(self) -> float:
        return self.stamp_ns / NS_PER_S


def odom_to_msg(stamp: Stamp, x: float, y: float, yaw: float, surge: float = 0.0,
                yaw_rate: float = 0.0) -> Odometry:
    """Vessel state -> nav_msgs/Odometry (see the module docstring)."""
    x, y, yaw, surge, yaw_rate = (float(v) for v in (x, y, yaw, surge, yaw_rate))
    _finite("odometry", x, y, yaw, surge, yaw_rate)
    msg = Odometry()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = MAP_FRAME
    msg.child_frame_id = BASE_FRAME
    msg.pose.pose.position.x = x
    msg.pose.pose.position.y = y
    msg.pose.pose.orientation = yaw_to_quaternion(yaw)
    msg.twist.twist.linear.x = surge
    msg.twist.twist.angular.z = yaw_rate
    return msg


def msg_to_odom(msg: Odometry, frame_id: str | None = MAP_FRAME,
                child_frame_id: str | None = BASE_FRAME) -> VesselOdometry:
    """nav_msgs/Odometry -> :class:`VesselOdometry`; validates frames and values."""
    _check_frame("odom", msg.header.frame_id, frame_id)
    if child_frame_id is not None and msg.child_frame_id != child_frame_id:
        raise ContractError(f"odom: child_frame_id must be {child_frame_id!r}, got {msg.child_frame_id!r}")
    p = msg.pose.pose.position
    tw = msg.twist.twist
    _finite("odom pose", p.x, p.y, p.z)
    _finite("odom twist", tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z)
    yaw = quaternion_to_yaw(msg.pose.pose.orientation)
    return VesselOdometry(stamp_ns(msg), p.x, p.y, yaw, tw.linear.x, tw.angular.z)


# --------------------------------------------------------------------------- point flow

def flow_to_msg(stamp: Stamp, u: float, v: float, allow_nan: bool = False) -> Vector3Stamped:
    """Flow (u east, v north) m/s -> Vector3Stamped in ``map``.

    ``allow_nan=True`` (``flow/true`` only) permits ``u = v = NaN`` = no water.
    """
    u, v = float(u), float(v)
    _check_flow_values(u, v, allow_nan)
    msg = Vector3Stamped()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = MAP_FRAME
    msg.vector.x = u
    msg.vector.y = v
    msg.vector.z = 0.0
    return msg


def _check_flow_values(u: float, v: float, allow_nan: bool) -> None:
    nan_u, nan_v = math.isnan(u), math.isnan(v)
    if nan_u or nan_v:
        if not allow_nan:
            raise ContractError(f"flow: NaN not allowed here (u={u}, v={v})")
        if nan_u != nan_v:
            raise ContractError(f"flow: no-water is u = v = NaN, got u={u}, v={v}")
        return
    _finite("flow", u, v)


def msg_to_flow(msg: Vector3Stamped, allow_nan: bool = False) -> tuple[float, float]:
    """Vector3Stamped -> (u, v) m/s; NaN only with ``allow_nan`` (``flow/true``)."""
    _check_frame("flow", msg.header.frame_id, MAP_FRAME)
    u, v, z = msg.vector.x, msg.vector.y, msg.vector.z
    _check_flow_values(u, v, allow_nan)
    if z != 0.0:
        raise ContractError(f"flow: vector.z must be 0 (2-D flow), got {z}")
    return u, v


# --------------------------------------------------------------------------- goal

def goal_to_msg(stamp: Stamp, x: float, y: float) -> PoseStamped:
    x, y = float(x), float(y)
    _finite("goal", x, y)
    msg = PoseStamped()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = MAP_FRAME
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.orientation.w = 1.0
    return msg


def msg_to_goal(msg: PoseStamped) -> tuple[float, float]:
    _check_frame("goal", msg.header.frame_id, MAP_FRAME)
    p = msg.pose.position
    _finite("goal", p.x, p.y, p.z)
    if p.z != 0.0:
        raise ContractError(f"goal: position.z must be 0, got {p.z}")
    _identity(msg.pose.orientation, "goal")
    return p.x, p.y


# --------------------------------------------------------------------------- thrust

def thrust_to_msg(stamp: Stamp, left: float, right: float) -> Vector3Stamped:
    """Left/right thrust (N) -> Vector3Stamped (x = left, y = right, z = 0).

    NaN / out-of-range values pass through: the thrusters node sanitises and
    counts them (never integrating them).
    """
    msg = Vector3Stamped()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = BASE_FRAME
    msg.vector.x = float(left)
    msg.vector.y = float(right)
    msg.vector.z = 0.0
    return msg


def msg_to_thrust(msg: Vector3Stamped) -> tuple[float, float]:
    """Vector3Stamped -> (left, right) N, unsanitised (see :func:`thrust_to_msg`)."""
    _check_frame("thrust/command", msg.header.frame_id, BASE_FRAME)
    if msg.vector.z != 0.0:
        raise ContractError(f"thrust/command: vector.z must be 0 (x = left N, y = right N), got {msg.vector.z}")
    return msg.vector.x, msg.vector.y


# --------------------------------------------------------------------------- energy

ENERGY_NAMES = ("thrust_impulse", "electrical")


@dataclass(frozen=True)
class EnergyReport:
    """Cumulative (episode) and last-step energy in both measures."""

    thrust_impulse: float        # N s, sum dt (|T_l| + |T_r|) since the episode start
    electrical: float            # J
    step_thrust_impulse: float   # N s, the last step
    step_electrical: float       # J, the last step


def energy_to_msg(stamp: Stamp, report: EnergyReport) -> JointState:
    vals = (report.thrust_impulse, report.electrical, report.step_thrust_impulse, report.step_electrical)
    vals = tuple(float(v) for v in vals)
    _finite("energy", *vals)
    if min(vals) < 0:
        raise ContractError(f"energy must be >= 0, got {vals}")
    msg = JointState()
    msg.header.stamp = as_time(stamp)
    msg.header.frame_id = BASE_FRAME
    msg.name = list(ENERGY_NAMES)
    msg.position = [vals[0], vals[1]]
    msg.velocity = [vals[2], vals[3]]
    # effort is unused; two zeros rather than an empty array, because Fast CDR pads
    # a trailing empty sequence with 4 bytes that plain rosbags readers reject.
    msg.effort = [0.0, 0.0]
    return msg


def msg_to_energy(msg: JointState) -> EnergyReport:
    if tuple(msg.name) != ENERGY_NAMES:
        raise ContractError(f"energy: name must be {list(ENERGY_NAMES)}, got {list(msg.name)}")
    if len(msg.position) != 2 or len(msg.velocity) != 2:
        raise ContractError(f"energy: position and velocity need 2 values, got {len(msg.position)} "
                            f"and {len(msg.velocity)}")
    vals = tuple(msg.position) + tuple(msg.velocity)
    _finite("energy", *vals)
    if min(vals) < 0:
        raise ContractError(f"energy must be >= 0, got {vals}")
    return EnergyReport(*vals)


# --------------------------------------------------------------------------- mission status

MISSION_STATES = ("running", "reached", "left_domain", "collided", "timed_out")
MISSION_STATUS_NAME = "khalasi/mission"
_STATUS_INT_KEYS = ("step", "episode", "bad_commands", "missed_commands", "missing_flow")
_STATUS_KEYS = ("state", "step", "episode", "distance_to_goal", "bad_commands", "missed_commands", "missing_flow")


@dataclass(frozen=True)
class MissionStatus:
    """The episode's state after ``step`` integrated control steps."""

    state: str
    step: int
    episode: int
    distance_to_goal: float = math.nan
    bad_commands: int = 0
    missed_commands: int = 0
    missing_flow: int = 0

    @property
    def done(self) -> bool:
        return self.state != "running"


def status_to_msg(stamp: Stamp, status: MissionStatus) -> DiagnosticArray:
    if status.state not in MISSION_STATES:
        raise ContractError(f"mission state must be one of {MISSION_STATES}, got {status.state!r}")
    for k in _STATUS_INT_KEYS:
        v = getattr(status, k)
        if int(v) != v or v < 0:
            raise ContractError(f"mission status {k} must be an integer >= 0, got {v!r}")
    msg = DiagnosticArray()
    msg.header.stamp = as_time(stamp)
    st = DiagnosticStatus()
    st.name = MISSION_STATUS_NAME
    st.level = DiagnosticStatus.OK if status.state in ("running", "reached") else DiagnosticStatus.WARN
    st.message = status.state
    st.values = [KeyValue(key=k, value=(status.state if k == "state" else
                                        repr(float(status.distance_to_goal)) if k == "distance_to_goal" else
                                        str(int(getattr(status, k)))))
                 for k in _STATUS_KEYS]
    msg.status = [st]
    return msg


def msg_to_status(msg: DiagnosticArray) -> MissionStatus:
    mine = [s for s in msg.status if s.name == MISSION_STATUS_NAME]
    if len(mine) != 1:
        raise ContractError(f"mission/status: expected one status named {MISSION_STATUS_NAME!r}, "
                            f"got {[s.name for s in msg.status]}")
    values = {kv.key: kv.value for kv in mine[0].values}
    missing = [k for k in _STATUS_KEYS if k not in values]
    if missing:
        raise ContractError(f"mission/status: missing keys {missing}")
    state = values["state"]
    if state not in MISSION_STATES:
        raise ContractError(f"mission/status: unknown state {state!r}")
    ints = {}
    for k in _STATUS_INT_KEYS:
        try:
            ints[k] = int(values[k])
        except ValueError:
            raise ContractError(f"mission/status: {k} = {values[k]!r} is not an integer") from None
        if ints[k] < 0:
            raise ContractError(f"mission/status: {k} must be >= 0, got {ints[k]}")
    dist = _float(values["distance_to_goal"], "mission/status distance_to_goal")
    return MissionStatus(state=state, distance_to_goal=dist, **ints)


# --------------------------------------------------------------------------- reconstruction grid

GRID_ENCODING = "32FC4"
GRID_CHANNELS = ("vx", "vy", "std_vx", "std_vy")


@dataclass(frozen=True)
class FlowGrid:
    """A reconstructed flow grid.

    ``mean`` and ``std`` are float32 arrays (H, W, 2), ``[..., 0]`` = x (east),
    ``[..., 1]`` = y (north); row j is y ascending, column i is x ascending.
    Cell (j, i) is centred at ``(origin_x + (i + 0.5) res, origin_y + (j + 0.5) res)``.
    Geometry fields are None when the grid was decoded without its info message.
    """

    mean: np.ndarray
    std: np.ndarray
    stamp_ns: int
    origin: tuple[float, float] | None = None
    resolution: float | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape[:2]

    @property
    def has_geometry(self) -> bool:
        return self.origin is not None and self.resolution is not None

    def _need_geometry(self):
        if not self.has_geometry:
            raise ContractError("this FlowGrid was decoded without flow/reconstruction/info: no geometry")

    @property
    def centre(self) -> tuple[float, float]:
        """Grid centre, ``origin + (W, H) * res / 2``."""
        self._need_geometry()
        h, w = self.shape
        return (self.origin[0] + 0.5 * w * self.resolution, self.origin[1] + 0.5 * h * self.resolution)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """1-D arrays (x of each column, y of each row) of cell centres, m."""
        self._need_geometry()
        h, w = self.shape
        return (self.origin[0] + (np.arange(w) + 0.5) * self.resolution,
                self.origin[1] + (np.arange(h) + 0.5) * self.resolution)


def _grid_arrays(mean, std) -> tuple[np.ndarray, np.ndarray]:
    mean = np.asarray(mean)
    std = np.asarray(std)
    if mean.ndim != 3 or mean.shape[2] != 2 or mean.shape != std.shape or 0 in mean.shape:
        raise ContractError(f"grid mean and std must both be (H, W, 2) with H, W >= 1, got "
                            f"{mean.shape} and {std.shape}")
    mean = mean.astype(np.float32)
    std = std.astype(np.float32)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std))):
        raise ContractError("grid: mean and std must be finite")
    if np.any(std < 0):
        raise ContractError("grid: std must be >= 0")
    return mean, std


def grid_to_msg(mean, std, centre: Sequence[float], resolution: float,
                stamp: Stamp) -> tuple[Image, MapMetaData]:
    """(H, W, 2) mean and std around ``centre`` -> (Image 32FC4, MapMetaData).

    ``resolution`` is rounded to float32 (its wire type) before the origin is
    computed, so a grid decoded in-process or after transport is identical.
    Publish the MapMetaData first, then the Image.
    """
    mean, std = _grid_arrays(mean, std)
    res = float(np.float32(resolution))
    cx, cy = (float(c) for c in centre)
    _finite("grid geometry", res, cx, cy)
    if res <= 0:
        raise ContractError(f"grid: resolution must be > 0, got {resolution}")
    h, w = mean.shape[:2]
    origin = (cx - 0.5 * w * res, cy - 0.5 * h * res)
    return _grid_msgs(mean, std, origin, res, as_time(stamp))


def flow_grid_to_msg(grid: FlowGrid) -> tuple[Image, MapMetaData]:
    """A decoded :class:`FlowGrid` back to its two messages (exact)."""
    grid._need_geometry()
    mean, std = _grid_arrays(grid.mean, grid.std)
    return _grid_msgs(mean, std, grid.origin, float(np.float32(grid.resolution)), time_from_ns(grid.stamp_ns))


def _grid_msgs(mean, std, origin, res, stamp: Time) -> tuple[Image, MapMetaData]:
    h, w = mean.shape[:2]
    img = Image()
    img.header.stamp = stamp
    img.header.frame_id = MAP_FRAME
    img.height = h
    img.width = w
    img.encoding = GRID_ENCODING
    img.is_bigendian = 0
    img.step = w * 16
    img.data = np.concatenate([mean, std], axis=2).astype("<f4").tobytes()
    info = MapMetaData()
    info.map_load_time = Time(sec=stamp.sec, nanosec=stamp.nanosec)
    info.resolution = res
    info.width = w
    info.height = h
    info.origin.position.x = float(origin[0])
    info.origin.position.y = float(origin[1])
    info.origin.orientation.w = 1.0
    return img, info


def msg_to_grid(image: Image, info: MapMetaData | None = None) -> FlowGrid:
    """Image 32FC4 (+ its MapMetaData) -> :class:`FlowGrid`; validates both."""
    _check_frame("flow/reconstruction", image.header.frame_id, MAP_FRAME)
    if image.encoding != GRID_ENCODING:
        raise ContractError(f"flow/reconstruction: encoding must be {GRID_ENCODING!r}, got {image.encoding!r}")
    h, w = int(image.height), int(image.width)
    if h < 1 or w < 1:
        raise ContractError(f"flow/reconstruction: empty image {h} x {w}")
    if image.step < w * 16:
        raise ContractError(f"flow/reconstruction: step {image.step} < width * 16 = {w * 16}")
    if len(image.data) != h * image.step:
        raise ContractError(f"flow/reconstruction: {len(image.data)} data bytes, expected "
                            f"height * step = {h * image.step}")
    if image.step % 4:
        raise ContractError(f"flow/reconstruction: step {image.step} is not a multiple of 4")
    dtype = ">f4" if image.is_bigendian else "<f4"
    rows = np.frombuffer(image.data, dtype=dtype).reshape(h, image.step // 4)
    arr = rows[:, : w * 4].reshape(h, w, 4).astype(np.float32)
    if not np.all(np.isfinite(arr)):
        raise ContractError("flow/reconstruction: NaN or inf in the grid")
    if np.any(arr[..., 2:] < 0):
        raise ContractError("flow/reconstruction: negative std")
    t_ns = stamp_ns(image)
    if info is None:
        return FlowGrid(arr[..., :2], arr[..., 2:], t_ns)
    if ns_from_time(info.map_load_time) != t_ns:
        raise ContractError(f"flow/reconstruction/info: map_load_time {ns_from_time(info.map_load_time)} ns "
                            f"does not match the image stamp {t_ns} ns")
    if (info.width, info.height) != (w, h):
        raise ContractError(f"flow/reconstruction/info: {info.width} x {info.height} cells, image is {w} x {h}")
    res = float(info.resolution)
    ox, oy, oz = info.origin.position.x, info.origin.position.y, info.origin.position.z
    _finite("flow/reconstruction/info", res, ox, oy, oz)
    if res <= 0:
        raise ContractError(f"flow/reconstruction/info: resolution must be > 0, got {res}")
    _identity(info.origin.orientation, "flow/reconstruction/info")
    return FlowGrid(arr[..., :2], arr[..., 2:], t_ns, (ox, oy), res)


class GridPairer:
    """Pairs ``flow/reconstruction`` images with their info messages by stamp.

    Feed both subscriptions into it; each ``add_*`` returns the decoded
    :class:`FlowGrid` once both halves of a stamp are in (in either order),
    else None.  At most ``max_pending`` unmatched messages of each kind are
    kept (oldest dropped).  A malformed pair raises :class:`ContractError`.
    """

    def __init__(self, max_pending: int = STREAM_DEPTH):
        self.max_pending = int(max_pending)
        self._images: dict[int, Image] = {}
        self._infos: dict[int, MapMetaData] = {}

    def _trim(self, d: dict) -> None:
        while len(d) > self.max_pending:
            d.pop(min(d))

    def add_image(self, image: Image) -> FlowGrid | None:
        t = stamp_ns(image)
        info = self._infos.pop(t, None)
        if info is None:
            self._images[t] = image
            self._trim(self._images)
            return None
        return msg_to_grid(image, info)

    def add_info(self, info: MapMetaData) -> FlowGrid | None:
        t = ns_from_time(info.map_load_time)
        image = self._images.pop(t, None)
        if image is None:
            self._infos[t] = info
            self._trim(self._infos)
            return None
        return msg_to_grid(image, info)


# --------------------------------------------------------------------------- markers

MARKER_NS_GOAL = "goal"
MARKER_NS_TRAJECTORY = "trajectory"
MARKER_NS_FLOW = "flow"

GOAL_COLOR = (1.0, 0.55, 0.0, 0.8)        # orange, as the paper's figures
TRAJECTORY_COLOR = (0.9, 0.1, 0.1, 1.0)   # red agent


def _color(rgba: Sequence[float]) -> ColorRGBA:
    """ColorRGBA with float32-rounded channels (their wire type), so local == received."""
    r, g, b, a = (float(np.float32(c)) for c in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _marker(stamp: Stamp, ns: str, mtype: int, marker_id: int = 0) -> Marker:
    m = Marker()
    m.header.stamp = as_time(stamp)
    m.header.frame_id = MAP_FRAME
    m.ns = ns
    m.id = int(marker_id)
    m.type = mtype
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    return m


def goal_marker(stamp: Stamp, x: float, y: float, radius: float, color=GOAL_COLOR) -> Marker:
    """Flat cylinder of the goal radius at the goal."""
    _finite("goal marker", float(x), float(y), float(radius))
    m = _marker(stamp, MARKER_NS_GOAL, Marker.CYLINDER)
    m.pose.position.x = float(x)
    m.pose.position.y = float(y)
    m.scale.x = m.scale.y = 2.0 * float(radius)
    m.scale.z = 0.2
    m.color = _color(color)
    return m


def trajectory_marker(stamp: Stamp, xs: Iterable[float], ys: Iterable[float], width: float = 0.5,
                      color=TRAJECTORY_COLOR, marker_id: int = 0) -> Marker:
    """Line strip through the visited positions (m)."""
    m = _marker(stamp, MARKER_NS_TRAJECTORY, Marker.LINE_STRIP, marker_id)
    m.scale.x = float(width)
    m.color = _color(color)
    m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in zip(xs, ys)]
    return m


def flow_arrows_marker(stamp: Stamp, x, y, u, v, seconds_per_metre: float = 10.0, head: float = 0.3,
                       peak_speed: float | None = None) -> Marker:
    """Flow arrows as one coloured LINE_LIST: shaft plus two head barbs each.

    An arrow starts at (x, y) and is ``seconds_per_metre * (u, v)`` long; the
    colour runs blue (still) to red (``peak_speed``).  NaN samples are skipped.
    """
    x, y, u, v = (np.asarray(a, dtype=np.float64).ravel() for a in (x, y, u, v))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(u) & np.isfinite(v)
    x, y, u, v = x[ok], y[ok], u[ok], v[ok]
    m = _marker(stamp, MARKER_NS_FLOW, Marker.LINE_LIST)
    m.scale.x = 0.3
    m.color = _color((1.0, 1.0, 1.0, 1.0))
    speed = np.hypot(u, v)
    top = peak_speed if peak_speed else (float(speed.max()) if speed.size else 1.0)
    frac = np.clip(speed / (top if top > 0 else 1.0), 0.0, 1.0)
    dx, dy = seconds_per_metre * u, seconds_per_metre * v
    tx, ty = x + dx, y + dy
    pts, cols = [], []
    for i in range(x.size):
        c = _color((frac[i], 0.2, 1.0 - frac[i], 1.0))
        segs = [(x[i], y[i], tx[i], ty[i])]
        for sgn in (1.0, -1.0):  # barbs at +-150 degrees from the shaft
            ca, sa = math.cos(sgn * 2.618), math.sin(sgn * 2.618)
            segs.append((tx[i], ty[i], tx[i] + head * (ca * dx[i] - sa * dy[i]),
                         ty[i] + head * (sa * dx[i] + ca * dy[i])))
        for x0, y0, x1, y1 in segs:
            pts += [Point(x=float(x0), y=float(y0), z=0.0), Point(x=float(x1), y=float(y1), z=0.0)]
            cols += [c, c]
    m.points = pts
    m.colors = cols
    return m


def markers_msg(markers: Iterable[Marker]) -> MarkerArray:
    return MarkerArray(markers=list(markers))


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
    # markers
    "MARKER_NS_GOAL", "MARKER_NS_TRAJECTORY", "MARKER_NS_FLOW", "goal_marker", "trajectory_marker",
    "flow_arrows_marker", "markers_msg",
]
