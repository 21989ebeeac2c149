"""The vessel simulator node: integrates the boat, keeps simulated time, reports energy.

``python -m khalasi_thrusters.node --ros-args -p mode:=lockstep -p goal_x:=290.0 ...``

It owns ``/clock`` (everything else runs with ``use_sim_time``), publishes
``odom``, ``energy``, ``mission/status``, the latched ``goal`` and
``markers`` (goal, trajectory), and consumes ``flow/true`` (from
``khalasi_flow_sim``) and ``thrust/command`` (from the policy), all as the
contract in :mod:`khalasi_msgs_py.contract` says.  The per-step logic is the
pure :class:`khalasi_thrusters.mission.MissionStepper`; this node only moves
messages and time.

Step k (stamp ``t_k = k * control_dt``; k counts across episodes so stamps
never repeat):

1. publish ``/clock`` = t_k and ``odom`` (pose p_k) stamped t_k;
2. the flow node answers ``flow/true`` stamped t_k (NaN = no water); on it
   the stepper classifies p_k (reached / left_domain / collided / timed_out /
   running) and ``energy`` and ``mission/status`` stamped t_k go out; a
   final status ends the episode here;
3. the ``thrust/command`` stamped t_k integrates the step (NaN or
   out-of-range commands are zeroed/clipped and counted, never integrated)
   and k -> k + 1.

``mode:=lockstep`` waits for the flow and the command stamped for the step,
so a run is deterministic and as fast as the graph answers.  If either has
not come ``command_timeout_s`` wall seconds after the step's odometry went
out, the last known true flow is used (``missing_flow``) and/or the last
command is held (``missed_commands``).  Messages with an older stamp are
ignored.  Before step 0 the node waits until ``odom`` has
``wait_odom_subscribers`` subscribers, ``energy`` has
``wait_energy_subscribers`` and ``flow/true``/``thrust/command`` have
``wait_flow_publishers``/``wait_thrust_publishers`` publishers (at most
``startup_timeout_s``), so the first messages are not lost to discovery.
Each publisher matches each remote subscriber on its own: ``odom`` having
the recorder does not mean ``energy`` has it yet, and ``energy`` is not
latched, so a recorder that ``energy`` matches a moment after step 0 never
gets step 0's report (the mission runner asks for 1: its recorder).  The same
holds for the other nodes' writers, which this node cannot see from its
readers: ``wait_links`` (``"node:topic>=n, ..."``) also waits until each named
node's ``khalasi/<node>/links`` diagnostics status reports at least n matched
subscriptions on that topic (the mission runner lists every per-pose topic
of its graph: a step-0 command or sample lost to a writer that matched late
changes the episode).

Faults (counted in every ``mission/status``, each kind logged through its own
rate limit so one never hides another): a ``flow/true`` the contract refuses
(malformed, NaN in one component only, a speed above ``MAX_FLOW_SPEED``) is
``rejected_flow`` and a malformed ``thrust/command`` (wrong frame, z != 0,
unreadable stamp) ``rejected_commands``: both are ignored, so the step waits
for a valid message and after ``command_timeout_s`` holds the last flow /
command as above.  A flow or command stamped for another step (late,
repeated, ahead) is ``ignored_stamps``.  NaN / inf / out-of-range thrust values
are not rejected but zeroed / clipped (``bad_commands``).  An unexpected
exception in a callback is ``callback_errors`` (``strict``: the node stops
with a named failure, exit 3).

``mode:=realtime`` steps on a wall-clock timer of ``control_dt`` with the
newest command (held and counted when older than ``command_timeout_s``) and
the newest true flow for the current stamp (else the last known, counted).

Episode end: the final status, then ``on_end:=idle`` (stop stepping, keep
running) or ``on_end:=reset`` (a new episode from the start pose, up to
``max_episodes``; 0 = no limit).

Goals at run time: a ``goal_pose`` (what RViz's and Foxglove's goal tools
publish) while idle starts the next episode towards it from where the boat
is, moving as it moves (stamps go on, step count and energy start again);
while an episode runs it replaces that episode's goal; before step 0 it is
the first episode's goal.  ``goal`` re-publishes the goal being flown.
"""
from __future__ import annotations

import math
import sys
import time
from collections import Counter

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import (STRICT_PARAMETER, KindThrottle, declare_parameter_table, frange, guarded,
                                        irange, run_node, strict_default)

from .episode import RUNNING
from .mission import MissionConfig, MissionStepper
from .vessel import VesselParams

MODES = ("lockstep", "realtime")
ON_END = ("idle", "reset")




# name: (default, description, range or None)
PARAMETERS = {
    "mode": ("lockstep", "lockstep (wait for each step's flow and command) or realtime (wall-clock rate)", None),
    "control_dt": (0.5, "control step, s (simulated)", frange(1e-3, 60.0)),
    "max_steps": (1500, "steps per episode before timed_out", irange(1, 10_000_000)),
    "goal_radius": (5.0, "reached when the distance to the goal is below this, m", frange(1e-3, 1e4)),
    "start_x": (20.0, "start position x, m (map)", None),
    "start_y": (50.0, "start position y, m (map)", None),
    "start_yaw": (0.0, "start heading, rad (0 = east, counter-clockwise)", frange(-math.pi, math.pi)),
    "goal_x": (290.0, "goal x, m (map); published latched on goal", None),
    "goal_y": (50.0, "goal y, m (map)", None),
    "x_min": (0.0, "domain west edge, m (left_domain outside [x_min, x_max] x [y_min, y_max])", None),
    "x_max": (300.0, "domain east edge, m", None),
    "y_min": (0.0, "domain south edge, m", None),
    "y_max": (100.0, "domain north edge, m", None),
    "command_timeout_s": (5.0, "wall s to wait for a step's command/flow (lockstep); command age limit (realtime)",
                          frange(1e-3, 3600.0)),
    "on_end": ("idle", "after an episode: idle (stop stepping) or reset (start again)", None),
    "max_episodes": (0, "with on_end reset: episodes to run, 0 = unlimited", irange(0, 1_000_000_000)),
    "wait_odom_subscribers": (2, "subscribers odom must have before step 0 (flow sim + policy)", irange(0, 1000)),
    "wait_energy_subscribers": (0, "subscribers energy must have before step 0 (a recorder: energy is not latched, "
                                "one matched late misses the first reports)", irange(0, 1000)),
    "wait_flow_publishers": (1, "publishers flow/true must have before step 0", irange(0, 1000)),
    "wait_thrust_publishers": (1, "publishers thrust/command must have before step 0", irange(0, 1000)),
    "wait_links": ("", "other nodes' writers to wait for before step 0: 'node:topic>=n, ...' (their diagnostics "
                   "links status); empty = none", None),
    "startup_timeout_s": (120.0, "wall s to wait for those before starting anyway (a cold cylinder cache "
                          "takes ~30 s to build)", frange(0.0, 3600.0)),
    "markers_every": (10, "publish goal + trajectory markers every N steps (0 = only at episode end)",
                      irange(0, 1_000_000)),
    "max_thrust": (VesselParams.max_thrust, "T, N: forward limit per thruster (reverse T/2)", frange(1e-6, 1e6)),
    "mass": (VesselParams.mass, "kg", frange(1e-6, 1e9)),
    "surge_damping": (VesselParams.surge_damping, "c_s, N s/m", frange(1e-6, 1e9)),
    "arm": (VesselParams.arm, "thruster offset from the centreline, m", frange(1e-6, 1e3)),
    "yaw_inertia": (VesselParams.yaw_inertia, "I_z, kg m^2", frange(1e-6, 1e9)),
    "yaw_damping": (VesselParams.yaw_damping, "c_r, N m s/rad", frange(1e-6, 1e9)),
    "kinematic": (VesselParams.kinematic, "zero-inertia vessel model", None),
    "battery_voltage": (VesselParams.battery_voltage, "V_in, V (electrical energy)", frange(1e-6, 1e6)),
    "motor_resistance": (VesselParams.motor_resistance, "R, ohm (electrical energy)", frange(1e-6, 1e6)),
    "publish_clock": (True, "publish /clock (a fleet has one clock owner: the other boats' nodes set false)", None),
    "warn_period": (5.0, "wall s between two warnings of the same kind", frange(0.0, 3600.0)),
    STRICT_PARAMETER[0]: (strict_default(), STRICT_PARAMETER[1], None),
}


#: wall s after which a node still waiting for its peers says once what it waits for
STARTUP_NOTE_S = 10.0


class ThrustersNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("thrusters", **kwargs)
        p = declare_parameter_table(self, PARAMETERS)
        if p["mode"] not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {p['mode']!r}")
        if p["on_end"] not in ON_END:
            raise ValueError(f"on_end must be one of {ON_END}, got {p['on_end']!r}")
        self.p = p
        vessel = VesselParams(max_thrust=p["max_thrust"], mass=p["mass"], surge_damping=p["surge_damping"],
                              arm=p["arm"], yaw_inertia=p["yaw_inertia"], yaw_damping=p["yaw_damping"],
                              kinematic=p["kinematic"], battery_voltage=p["battery_voltage"],
                              motor_resistance=p["motor_resistance"])
        self.cfg = MissionConfig(dt=p["control_dt"], max_steps=p["max_steps"], goal_radius=p["goal_radius"],
                                 bounds=(p["x_min"], p["x_max"], p["y_min"], p["y_max"]), vessel=vessel)
        self.start = (p["start_x"], p["start_y"])
        self.goal = (p["goal_x"], p["goal_y"])
        for what, val in (("start", self.start), ("goal", self.goal)):
            if not all(math.isfinite(v) for v in val):
                raise ValueError(f"{what} must be finite, got {val}")
        self.lockstep = p["mode"] == "lockstep"
        self.link_waits = c.parse_link_waits(p["wait_links"])
        self.links: dict[str, dict[str, int]] = {}      # node -> topic -> matched, from their diagnostics
        self.dt_ns = round(self.cfg.dt * c.NS_PER_S)
        self.stepper = MissionStepper(self.cfg, 1)

        self.pub_clock = c.make_publisher(self, c.CLOCK) if p["publish_clock"] else None
        self.pub_odom = c.make_publisher(self, c.ODOM)
        self.pub_goal = c.make_publisher(self, c.GOAL)
        self.pub_energy = c.make_publisher(self, c.ENERGY)
        self.pub_status = c.make_publisher(self, c.MISSION_STATUS)
        self.pub_markers = c.make_publisher(self, c.MARKERS)
        self.sub_flow = c.make_subscription(self, c.FLOW_TRUE, self._on_flow)
        self.sub_thrust = c.make_subscription(self, c.THRUST_COMMAND, self._on_thrust)
        self.sub_goal_pose = c.make_subscription(self, c.GOAL_POSE, self._on_goal_pose)
        self.sub_diag = (c.make_subscription(self, c.DIAGNOSTICS, self._on_diagnostics, depth=c.STREAM_DEPTH)
                         if self.link_waits else None)
        self.started = False         # step 0 has gone out
        self.rejected_goals = 0      # malformed goal_pose messages (logged, ignored)

        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.k = 0                   # global step index: stamp t_k = k * dt
        self.episode = 0
        self.active = False          # an episode is being stepped
        self.classified = False      # the current pose has been classified
        self.flow_k = None           # true flow stamped t_k
        self.thrust_k = None         # command stamped t_k (lockstep)
        self.last_flow = (0.0, 0.0)  # last known true flow (finite)
        self.latest_cmd = None       # realtime: (left, right, steady time received)
        self.missed_commands = 0
        self.missing_flow = 0
        self.strict = bool(p["strict"])
        self.faults = Counter({k: 0 for k in c.STATUS_FAULT_KEYS})   # whole run, published in every status
        self.log = KindThrottle(self.get_logger(), p["warn_period"])
        self.trajectory: list[tuple[float, float]] = []
        self._t_wall0 = time.monotonic()

        self.timer = None
        self._startup_deadline = time.monotonic() + p["startup_timeout_s"]
        self._waiting_note = time.monotonic() + STARTUP_NOTE_S      # one "still waiting" line, then quiet
        self._startup_timer = self.create_timer(0.02, self._startup_check, clock=self.steady)
        self.get_logger().info(
            f"thrusters: {p['mode']}, dt {self.cfg.dt} s, max {self.cfg.max_steps} steps, start {self.start}, "
            f"goal {self.goal} (radius {self.cfg.goal_radius} m), bounds {self.cfg.bounds}")

    # ------------------------------------------------------------------ time helpers
    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    def _stamp(self):
        return c.time_from_ns(self.t_ns)

    # ------------------------------------------------------------------ start-up
    @guarded("start-up timer")
    def _startup_check(self) -> None:
        short_links = self._short_links()
        ready = (self.pub_odom.get_subscription_count() >= self.p["wait_odom_subscribers"]
                 and self.pub_energy.get_subscription_count() >= self.p["wait_energy_subscribers"]
                 and self.sub_flow.get_publisher_count() >= self.p["wait_flow_publishers"]
                 and self.sub_thrust.get_publisher_count() >= self.p["wait_thrust_publishers"]
                 and not short_links)
        late = time.monotonic() >= self._startup_deadline
        if not (ready or late):
            if self._waiting_note is not None and time.monotonic() >= self._waiting_note:
                self._waiting_note = None
                self.get_logger().info(f"still waiting for the peers after {STARTUP_NOTE_S:g} s: {self._peers()}")
            return
        if not ready:
            self.get_logger().warn(
                f"starting without the expected peers after {self.p['startup_timeout_s']} s: {self._peers()}")
        self._startup_timer.cancel()
        self.destroy_timer(self._startup_timer)
        if self.sub_diag is not None:          # the links matter only before step 0
            self.destroy_subscription(self.sub_diag)
            self.sub_diag = None
        period = self.p["command_timeout_s"] if self.lockstep else self.cfg.dt
        self.timer = self.create_timer(period, self._on_timer, clock=self.steady)
        self.started = True
        self._start_episode()

    def _peers(self) -> str:
        short_links = self._short_links()
        return (f"odom has {self.pub_odom.get_subscription_count()} subscribers, energy "
                f"{self.pub_energy.get_subscription_count()}, flow/true {self.sub_flow.get_publisher_count()} and "
                f"thrust/command {self.sub_thrust.get_publisher_count()} publishers"
                + (f"; writers short of their links: {', '.join(short_links)}" if short_links else ""))

    def _short_links(self) -> list[str]:
        """``wait_links`` entries not yet reported, as 'node:topic m/n'."""
        out = []
        for (node, topic), need in self.link_waits.items():
            have = self.links.get(node, {}).get(topic)
            if have is None or have < need:
                out.append(f"{node}:{topic} {'-' if have is None else have}/{need}")
        return out

    @guarded("diagnostics")
    def _on_diagnostics(self, msg) -> None:
        try:
            self.links.update(c.msg_to_links(msg))
        except c.ContractError as err:           # another node's malformed report: not ours to trust
            self.log.warn("diagnostics", f"ignoring a diagnostics message: {err}")

    # ------------------------------------------------------------------ episode
    def _start_episode(self, from_here: bool = False) -> None:
        if from_here:
            self.stepper.continue_to(self.goal)
        else:
            self.stepper.reset(self.start, self.goal, self.p["start_yaw"])
        self.missed_commands = 0
        self.missing_flow = 0
        self.trajectory = []
        self.active = True
        self.pub_goal.publish(c.goal_to_msg(self._stamp(), *self.goal))
        self.get_logger().info(f"episode {self.episode} starts at t = {self.t_ns / c.NS_PER_S} s")
        self._begin_step()

    def _begin_step(self) -> None:
        self.classified = False
        self.flow_k = None
        self.thrust_k = None
        s = self.stepper.state
        self.trajectory.append((float(s.x[0]), float(s.y[0])))
        stamp = self._stamp()
        if self.pub_clock is not None:
            self.pub_clock.publish(c.clock_to_msg(stamp))
        self.pub_odom.publish(c.odom_to_msg(stamp, s.x[0], s.y[0], s.yaw[0], s.surge[0], s.yaw_rate[0]))
        every = self.p["markers_every"]
        if every and self.stepper.steps[0] % every == 0:
            self._publish_markers()
        if self.lockstep and self.timer is not None:
            self.timer.reset()

    def _classify(self, u: float, v: float) -> None:
        status = int(self.stepper.observe(u, v)[0])
        self.classified = True
        if math.isfinite(u) and math.isfinite(v):
            self.last_flow = (u, v)
        m = self.stepper
        stamp = self._stamp()
        self.pub_energy.publish(c.energy_to_msg(stamp, c.EnergyReport(
            float(m.thrust_impulse[0]), float(m.electrical[0]),
            float(m.step_thrust_impulse[0]), float(m.step_electrical[0]))))
        self.pub_status.publish(c.status_to_msg(stamp, self._status()))
        if status != RUNNING:
            self._end_episode()

    def _status(self) -> c.MissionStatus:
        m = self.stepper
        return c.MissionStatus(state=m.status_name(0), step=int(m.steps[0]), episode=self.episode,
                               distance_to_goal=float(m.distance_to_goal[0]),
                               bad_commands=int(m.bad_commands[0]), missed_commands=self.missed_commands,
                               missing_flow=self.missing_flow, **{k: int(self.faults[k]) for k in c.STATUS_FAULT_KEYS})

    def _step(self, left: float, right: float) -> None:
        self.stepper.step(left, right)
        self.k += 1
        self._begin_step()

    def _end_episode(self) -> None:
        self.active = False
        st = self._status()
        s = self.stepper.summary(0)
        self.get_logger().info(
            f"episode {self.episode}: {st.state} after {st.step} steps, thrust impulse {s['thrust_impulse']:.3f} N s, "
            f"electrical {s['electrical']:.1f} J, distance to goal {st.distance_to_goal:.2f} m, "
            f"{st.bad_commands} bad / {st.missed_commands} missed commands, {st.missing_flow} missing flow")
        self._publish_markers()
        more = self.p["max_episodes"] == 0 or self.episode + 1 < self.p["max_episodes"]
        if self.p["on_end"] == "reset" and more:
            self.episode += 1
            self.k += 1
            self._start_episode()
        else:
            self.get_logger().info("idle")

    def _publish_markers(self) -> None:
        stamp = self._stamp()
        xs, ys = zip(*self.trajectory) if self.trajectory else ((), ())
        self.pub_markers.publish(c.markers_msg([c.goal_marker(stamp, *self.goal, self.cfg.goal_radius),
                                                c.trajectory_marker(stamp, xs, ys)]))

    # ------------------------------------------------------------------ inputs
    def _reject(self, key: str, what: str, err: Exception) -> None:
        self.faults[key] += 1
        self.log.warn(key, f"rejected {what} ({self.faults[key]} so far): {err}")

    def _ignore(self, what: str, t: int) -> None:
        self.faults["ignored_stamps"] += 1
        when = "ahead of" if t > self.t_ns else "not for"
        self.log.warn(f"ignored_{what}", f"ignored {what} stamped {t} ns: {when} step t = {self.t_ns} ns "
                                         f"({self.faults['ignored_stamps']} ignored so far)")

    @guarded("goal_pose callback")
    def _on_goal_pose(self, msg) -> None:
        try:
            goal = c.msg_to_goal_pose(msg)
        except c.ContractError as err:
            self.rejected_goals += 1
            self.log.warn("rejected_goal_pose", f"rejected goal_pose ({self.rejected_goals} so far): {err}")
            return
        self.goal = (float(goal[0]), float(goal[1]))
        if not self.started:
            self.get_logger().info(f"goal_pose {self.goal}: the first episode's goal")
        elif self.active:
            self.stepper.goal[0] = self.goal
            self.pub_goal.publish(c.goal_to_msg(self._stamp(), *self.goal))
            self.get_logger().info(f"goal_pose {self.goal}: replaces the goal of episode {self.episode}")
        else:
            self.get_logger().info(f"goal_pose {self.goal}: episode {self.episode + 1} from here")
            self.episode += 1
            self.k += 1
            self._start_episode(from_here=True)

    @guarded("flow/true callback")
    def _on_flow(self, msg) -> None:
        try:
            u, v = c.msg_to_flow(msg, allow_nan=True)
            t = c.stamp_ns(msg)
        except c.ContractError as err:
            self._reject("rejected_flow", "flow/true", err)
            return
        if not self.active or self.classified or t != self.t_ns:
            if self.active:
                self._ignore("flow/true", t)
            return
        self.flow_k = (u, v)
        if self.lockstep:
            self._classify(u, v)
            self._maybe_step()

    @guarded("thrust/command callback")
    def _on_thrust(self, msg) -> None:
        try:
            left, right = c.msg_to_thrust(msg)
            t = c.stamp_ns(msg)
        except c.ContractError as err:
            self._reject("rejected_commands", "thrust/command", err)
            return
        if not self.lockstep:
            self.latest_cmd = (left, right, time.monotonic())
            return
        if not self.active or t != self.t_ns or self.thrust_k is not None:
            if self.active:
                self._ignore("thrust/command", t)
            return
        self.thrust_k = (left, right)
        self._maybe_step()

    def _maybe_step(self) -> None:
        if self.active and self.classified and self.thrust_k is not None:
            self._step(*self.thrust_k)

    def _held(self) -> tuple[float, float]:
        lt = self.stepper.last_thrust[0]
        return float(lt[0]), float(lt[1])

    @guarded("step timer")
    def _on_timer(self) -> None:
        if not self.active:
            return
        if self.lockstep:
            if not self.classified:
                self.missing_flow += 1
                self.get_logger().warn(f"no flow/true for t = {self.t_ns / c.NS_PER_S} s within "
                                       f"{self.p['command_timeout_s']} s: using the last known value",
                                       throttle_duration_sec=5.0)
                self._classify(*self.last_flow)
            if self.active and self.classified:
                if self.thrust_k is None:
                    self.missed_commands += 1
                    self.get_logger().warn(f"no thrust/command for t = {self.t_ns / c.NS_PER_S} s within "
                                           f"{self.p['command_timeout_s']} s: holding the last command",
                                           throttle_duration_sec=5.0)
                    self._step(*self._held())
                else:                        # the command came, only the flow was late
                    self._step(*self.thrust_k)
            return
        # realtime: one step per tick with whatever is newest
        if not self.classified:
            if self.flow_k is None:
                self.missing_flow += 1
                self._classify(*self.last_flow)
            else:
                self._classify(*self.flow_k)
        if not self.active:
            return
        cmd = self.latest_cmd
        if cmd is None or time.monotonic() - cmd[2] > self.p["command_timeout_s"]:
            self.missed_commands += 1
            self._step(*self._held())
        else:
            self._step(cmd[0], cmd[1])


def main(args=None) -> int:
    return run_node(ThrustersNode, "thrusters", fatal=(ValueError,), args=args)


if __name__ == "__main__":
    sys.exit(main())
