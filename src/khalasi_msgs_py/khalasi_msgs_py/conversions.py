"""numpy / plain values <-> contract messages, each validating what it reads.

One ``*_to_msg`` / ``msg_to_*`` pair per topic (see :mod:`khalasi_msgs_py.contract`
for the mapping of each); every decoder raises :class:`ContractError` on a
malformed message.  :class:`GridPairer` pairs the reconstruction image with its
geometry message by stamp.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Quaternion, Vector3Stamped
from nav_msgs.msg import MapMetaData, Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState

from .stamps import NS_PER_S, Stamp, as_time, ns_from_time, seconds_from_time, stamp_ns, time_from_ns
from .topics import BASE_FRAME, MAP_FRAME, STREAM_DEPTH, ContractError

# --------------------------------------------------------------------------- plausibility bounds

#: m/s: the largest |(u, v)| a flow message may carry.  Above the fastest tidal races
#: measured (Saltstraumen, ~10 m/s) and 19x the cylinder wakes' 0.8 m/s design peak, so
#: only a broken source exceeds it; a finite 1e6 m/s flow would move the vessel 500 km
#: in one step.
MAX_FLOW_SPEED = 15.0
#: m: the largest |x|, |y| of a pose or goal in ``map`` (a local ENU frame; 10 000 km).
MAX_COORDINATE = 1e7
#: m/s and rad/s: the largest |surge| and |yaw rate| on ``odom`` (no surface vessel is near).
MAX_SURGE = 100.0
MAX_YAW_RATE = 100.0
#: m/s: the largest speed over ground two consecutive poses may imply (the vessel's 1.2 m/s
#: through the water plus a current up to MAX_FLOW_SPEED stays under 20); a jump beyond it
#: is a broken or hostile pose (checked by the GPR, whose window a wrong pose would corrupt).
MAX_POSE_SPEED = 50.0

# --------------------------------------------------------------------------- helpers

def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ContractError(f"{name}: non-finite value {v}")


def _coordinates(what: str, x: float, y: float) -> None:
    if abs(x) > MAX_COORDINATE or abs(y) > MAX_COORDINATE:
        raise ContractError(f"{what}: ({x}, {y}) m is beyond the plausibility bound |x|, |y| <= "
                            f"{MAX_COORDINATE:g} m")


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
    _coordinates("odom pose", p.x, p.y)
    if abs(tw.linear.x) > MAX_SURGE or abs(tw.angular.z) > MAX_YAW_RATE:
        raise ContractError(f"odom twist: surge {tw.linear.x} m/s or yaw rate {tw.angular.z} rad/s beyond the "
                            f"plausibility bounds {MAX_SURGE} m/s, {MAX_YAW_RATE} rad/s")
    yaw = quaternion_to_yaw(msg.pose.pose.orientation)
    return VesselOdometry(stamp_ns(msg), p.x, p.y, yaw, tw.linear.x, tw.angular.z)


# --------------------------------------------------------------------------- point flow

def flow_to_msg(stamp: Stamp, u: float, v: float, allow_nan: bool = False) -> Vector3Stamped:
    """Flow (u east, v north) m/s -> Vector3Stamped in ``map``.

    ``allow_nan=True`` permits ``u = v = NaN``: on ``flow/true`` no water, on
    ``flow/measured`` no sample for this stamp (a dropout, or no water).  A
    speed above :data:`MAX_FLOW_SPEED` is a ContractError.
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
    if math.hypot(u, v) > MAX_FLOW_SPEED:
        raise ContractError(f"flow: |(u, v)| = {math.hypot(u, v):.6g} m/s is beyond the plausibility bound "
                            f"{MAX_FLOW_SPEED} m/s")


def msg_to_flow(msg: Vector3Stamped, allow_nan: bool = False) -> tuple[float, float]:
    """Vector3Stamped -> (u, v) m/s; ``(NaN, NaN)`` only with ``allow_nan`` (see :func:`flow_to_msg`)."""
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
    _coordinates("goal", p.x, p.y)
    if p.z != 0.0:
        raise ContractError(f"goal: position.z must be 0, got {p.z}")
    _identity(msg.pose.orientation, "goal")
    return p.x, p.y


def msg_to_goal_pose(msg: PoseStamped) -> tuple[float, float]:
    """A goal sent at run time (``goal_pose``) -> (x, y) m in ``map``.

    Lenient where ``goal`` is strict, because people and tools send it: RViz's and Foxglove's goal
    tools put the drag direction in the orientation and may set z, both of which a position goal
    ignores.  The frame must be ``map`` (set the viewer's fixed frame to ``map``).
    """
    _check_frame("goal_pose", msg.header.frame_id, MAP_FRAME)
    p = msg.pose.position
    _finite("goal_pose", p.x, p.y)
    _coordinates("goal_pose", p.x, p.y)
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
#: The thrusters node's fault counters, published in every status after the fixed keys.
STATUS_FAULT_KEYS = ("rejected_flow", "rejected_commands", "ignored_stamps", "callback_errors")
_STATUS_INT_KEYS = ("step", "episode", "bad_commands", "missed_commands", "missing_flow", *STATUS_FAULT_KEYS)
_STATUS_KEYS = ("state", "step", "episode", "distance_to_goal", "bad_commands", "missed_commands", "missing_flow",
                *STATUS_FAULT_KEYS)
# a status from before the fault counters (an older bag) decodes with them at 0
_STATUS_OPTIONAL = frozenset(STATUS_FAULT_KEYS)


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
    rejected_flow: int = 0        # flow/true messages refused (malformed, implausible)
    rejected_commands: int = 0    # thrust/command messages refused (malformed)
    ignored_stamps: int = 0       # flow/true or thrust/command not stamped for the current step (late, repeated, ahead)
    callback_errors: int = 0      # unexpected exceptions in a callback (non-strict mode)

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
    missing = [k for k in _STATUS_KEYS if k not in values and k not in _STATUS_OPTIONAL]
    if missing:
        raise ContractError(f"mission/status: missing keys {missing}")
    state = values["state"]
    if state not in MISSION_STATES:
        raise ContractError(f"mission/status: unknown state {state!r}")
    ints = {}
    for k in _STATUS_INT_KEYS:
        try:
            ints[k] = int(values.get(k, 0))
        except ValueError:
            raise ContractError(f"mission/status: {k} = {values[k]!r} is not an integer") from None
        if ints[k] < 0:
            raise ContractError(f"mission/status: {k} must be >= 0, got {ints[k]}")
    dist = _float(values["distance_to_goal"], "mission/status distance_to_goal")
    return MissionStatus(state=state, distance_to_goal=dist, **ints)


# --------------------------------------------------------------------------- node fault counters

#: ``diagnostics`` status names are this prefix + the node name (``khalasi/flow_sim``).
DIAGNOSTICS_PREFIX = "khalasi/"


#: suffix of the status that carries a node's publishers' matched-subscription counts
LINKS_SUFFIX = "/links"


def faults_to_msg(stamp: Stamp, node: str, counts, links=None) -> DiagnosticArray:
    """A node's fault counters (name -> integer >= 0) -> DiagnosticArray with one status.

    ``name = "khalasi/<node>"``, ``message`` = the total, ``level`` OK when it
    is 0 else WARN, ``values`` the counters sorted by name.  With ``links``
    (topic -> subscriptions its publisher has matched) a second status
    ``khalasi/<node>/links`` carries them (level OK): the writer's own view of
    who will receive what it publishes, which no other node can see.
    """
    items = sorted((str(k), int(v)) for k, v in dict(counts).items())
    if any(v < 0 for _, v in items):
        raise ContractError(f"diagnostics: counters must be >= 0, got {dict(items)}")
    total = sum(v for _, v in items)
    msg = DiagnosticArray()
    msg.header.stamp = as_time(stamp)
    st = DiagnosticStatus()
    st.name = DIAGNOSTICS_PREFIX + str(node)
    st.level = DiagnosticStatus.OK if total == 0 else DiagnosticStatus.WARN
    st.message = f"{total} faults"
    st.values = [KeyValue(key=k, value=str(v)) for k, v in items]
    msg.status = [st]
    if links is not None:
        matched = sorted((str(k), int(v)) for k, v in dict(links).items())
        if any(v < 0 for _, v in matched):
            raise ContractError(f"diagnostics: matched counts must be >= 0, got {dict(matched)}")
        lk = DiagnosticStatus()
        lk.name = st.name + LINKS_SUFFIX
        lk.level = DiagnosticStatus.OK
        lk.message = "matched subscriptions per published topic"
        lk.values = [KeyValue(key=k, value=str(v)) for k, v in matched]
        msg.status.append(lk)
    return msg


def msg_to_faults(msg: DiagnosticArray) -> dict[str, dict[str, int]]:
    """DiagnosticArray -> {node: {counter: value}} for every ``khalasi/<node>`` status in it (links excepted)."""
    return _integer_statuses(msg, links=False)


def msg_to_links(msg: DiagnosticArray) -> dict[str, dict[str, int]]:
    """DiagnosticArray -> {node: {topic: matched subscriptions}} for every ``khalasi/<node>/links`` status."""
    return _integer_statuses(msg, links=True)


def parse_link_waits(text: str) -> dict[tuple[str, str], int]:
    """``"node:topic>=n, ..."`` -> {(node, topic): n}: the writers' links a clock owner waits for.

    Each entry names a node (as its diagnostics call it), one of its published
    topics (relative, as in ``khalasi/<node>/links``) and the matched
    subscriptions it must report; ``""`` is none.  ValueError names a bad entry.
    """
    out: dict[tuple[str, str], int] = {}
    for entry in (e.strip() for e in str(text).split(",")):
        if not entry:
            continue
        head, sep, count = entry.partition(">=")
        node, colon, topic = head.strip().partition(":")
        try:
            n = int(count)
        except ValueError:
            n = -1
        if not (sep and colon and node.strip() and topic.strip()) or n < 0:
            raise ValueError(f"wait_links entry {entry!r} is not 'node:topic>=count' (count an integer >= 0)")
        out[(node.strip(), topic.strip())] = n
    return out


def _integer_statuses(msg: DiagnosticArray, links: bool) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for st in msg.status:
        if (not st.name.startswith(DIAGNOSTICS_PREFIX) or st.name == MISSION_STATUS_NAME
                or st.name.endswith(LINKS_SUFFIX) != links):
            continue
        vals = {}
        for kv in st.values:
            try:
                vals[kv.key] = int(kv.value)
            except ValueError:
                raise ContractError(f"diagnostics {st.name}: {kv.key} = {kv.value!r} is not an integer") from None
            if vals[kv.key] < 0:
                raise ContractError(f"diagnostics {st.name}: {kv.key} must be >= 0, got {vals[kv.key]}")
        name = st.name[len(DIAGNOSTICS_PREFIX):]
        out[name[:-len(LINKS_SUFFIX)] if links else name] = vals
    return out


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
