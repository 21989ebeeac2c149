"""The policy node: reconstruction + odometry + measured flow + goal -> stamped thrust command.

    python -m khalasi_policy.node --ros-args -p policy:=khalasi -p use_sim_time:=true

Subscribes ``flow/reconstruction`` (+ ``flow/reconstruction/info``), ``odom``,
``flow/measured``, ``goal`` and ``map`` (the chart, for a policy that sees it); publishes
``thrust/command`` (N, left/right) stamped with the stamp it answers.  Every odometry stamp gets exactly one
command:

* the policy's, as soon as the grid, odometry and goal of that stamp are in
  and the measured flow of that stamp too (a measured sample that has not
  come ``measurement_wait`` s after the grid counts as dropped, see
  :mod:`khalasi_policy.pilot`);
* zero thrust with a warning when an input of that stamp is malformed
  (ContractError), when the grid does not match the policy (size, resolution,
  not vessel-centred), or when the inputs are still incomplete
  ``input_timeout`` s (wall clock) after the odometry came;
* nothing for a stamp older than ``max_age`` s (message time) behind the
  newest odometry, or older than one already answered: it is superseded.

Odometry that goes back in time (a new run, a replay starting over) clears
every buffer (the goal is kept: it is latched).

When odometry stops for ``input_timeout`` s the node sends one zero command
(stamped with the last odometry stamp), so a realtime consumer holding the
last command does not keep a stale thrust.  Warnings are rate-limited per
kind (``warn_period``).  The node never raises out of a callback for bad
input: every rejection is counted in :attr:`CommandSync.counts`, published on
``diagnostics`` (``khalasi/policy``).  A ``flow/measured`` of ``(NaN, NaN)``
is the sensor's "no sample for this stamp": the stamp is answered at once
without it.  An unexpected exception (a bug) is counted as
``callback_errors``; under ``strict`` it stops the node with a named failure
(exit 3), as does a failing controller (otherwise: zero thrust).

The node only decodes messages and publishes; when to answer which stamp is
decided by the pure :class:`khalasi_policy.sync.CommandSync` (unit-tested
without ROS).

Parameters: ``policy`` (a shipped name, a policy file, or the reference
controllers ``go_to_goal`` / ``drift``), ``input_timeout``,
``measurement_wait``, ``max_age``, ``centre_tolerance``, ``warn_period``,
``torch_threads``, ``vrx_thrusters`` (also publish each thruster's command as
``std_msgs/Float64`` in N on ``thrusters/left/thrust`` / ``thrusters/right/thrust``,
VRX's convention; docs/real_boat_and_fleet.md maps it to a motor's duty).
"""
from __future__ import annotations

import sys
import time
from collections import Counter

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import (STRICT_PARAMETER, FaultCounters, declare_parameter_table, frange, guarded,
                                        irange, run_node, strict_default)

from khalasi_flow_sim import Chart

from .pilot import Pilot, StepInputs, load_controller
from .sync import CommandSync

PARAMETERS = {
    "policy": ("khalasi", "shipped policy name (khalasi, naive), a policy .pt file, or go_to_goal / drift", None),
    "input_timeout": (1.0, "wall s after an odometry message before its stamp is answered with zero thrust",
                      frange(0.01, 600.0)),
    "measurement_wait": (0.2, "wall s to wait for the measured flow after the grid before treating it as dropped",
                         frange(0.0, 60.0)),
    "max_age": (1.0, "inputs more than this many s (message time) behind the newest odometry are dropped",
                frange(0.0, 1e6)),
    "centre_tolerance": (0.01, "m; the grid centre must be this close to the vessel", frange(0.0, 1e3)),
    "warn_period": (5.0, "s between two warnings of the same kind", frange(0.0, 3600.0)),
    "torch_threads": (1, "torch intra-op threads", irange(1, 64)),
    "vrx_thrusters": (False, "also publish each thruster's command as std_msgs/Float64 in N on "
                             "thrusters/left/thrust and thrusters/right/thrust (VRX, motor drivers)", None),
    "deadline_s": (0.0, "s a goal may take, for a policy that sees the time left and its deadline-aware shield "
                        "(0 = its training budget, max_steps * dt)", frange(0.0, 1e7)),
    "diagnostics_period": (1.0, "wall s between two diagnostics messages (when a counter changed)",
                           frange(0.01, 3600.0)),
    STRICT_PARAMETER[0]: (strict_default(), STRICT_PARAMETER[1] + "; also a failing controller", None),
}
#: counters published on ``diagnostics`` from the start (CommandSync adds more as they happen)
FAULT_KEYS = ("bad_odometry", "bad_measured flow", "bad_reconstruction", "bad_goal", "bad_map", "no_sample",
              "flow_dropped",
              "dropped_old", "repeated_odometry", "late_inputs", "zero_bad_input", "zero_mismatch",
              "zero_missing_input", "zero_policy_error")


class PolicyNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("policy", **kwargs)
        p = declare_parameter_table(self, PARAMETERS)
        self.warn_period = float(p["warn_period"])

        import torch
        torch.set_num_threads(int(p["torch_threads"]))
        controller, env_cfg, label = load_controller(str(p["policy"]))   # PolicyLoadError -> main reports, exit 1
        self.pilot = Pilot(controller, env_cfg, float(p["centre_tolerance"]), deadline_s=float(p["deadline_s"]))
        self.goal_stamp: int | None = None
        self.get_logger().info(f"policy {label}: grid {env_cfg.gpr.grid_size} x {env_cfg.gpr.grid_size} "
                               f"over {env_cfg.gpr.extent} m, max thrust {env_cfg.vessel.max_thrust} N")

        self._last_warn: dict[str, float] = {}
        self._suppressed: Counter = Counter()
        self.pairer = c.GridPairer()
        self.sync = CommandSync(self._decide, self._publish, self._warn,
                                max_age_ns=int(float(p["max_age"]) * c.NS_PER_S),
                                input_timeout=float(p["input_timeout"]),
                                measurement_wait=float(p["measurement_wait"]), on_restart=self._on_restart,
                                strict=bool(p["strict"]))
        self.strict = bool(p["strict"])
        self.pub = c.make_publisher(self, c.THRUST_COMMAND)
        self.diagnostics = FaultCounters(self, FAULT_KEYS, p["diagnostics_period"], counts=self.sync.counts,
                                         links={c.THRUST_COMMAND: self.pub})
        self.faults = self.sync.counts
        self.pub_vrx = ((c.make_publisher(self, c.THRUSTER_LEFT), c.make_publisher(self, c.THRUSTER_RIGHT))
                        if p["vrx_thrusters"] else None)
        self.subs = [
            c.make_subscription(self, c.ODOM, self._on_odom),
            c.make_subscription(self, c.FLOW_MEASURED, self._on_flow),
            c.make_subscription(self, c.FLOW_RECONSTRUCTION, self._on_image),
            c.make_subscription(self, c.FLOW_RECONSTRUCTION_INFO, self._on_info),
            c.make_subscription(self, c.GOAL, self._on_goal),
            c.make_subscription(self, c.GOAL_POSE, self._on_goal_pose),
            c.make_subscription(self, c.MAP, self._on_map),
        ]
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watchdog = self.create_timer(0.05, self._on_watchdog, clock=self.steady)

    # ---- effects the sync asks for ------------------------------------------------------
    def _warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        last = self._last_warn.get(kind)
        if last is not None and now - last < self.warn_period:
            self._suppressed[kind] += 1
            return
        extra = f" (+{self._suppressed[kind]} similar)" if self._suppressed[kind] else ""
        self._suppressed[kind] = 0
        self._last_warn[kind] = now
        self.get_logger().warning(text + extra)

    def _publish(self, stamp: int, left: float, right: float) -> None:
        self.pub.publish(c.thrust_to_msg(c.time_from_ns(stamp), left, right))
        if self.pub_vrx is not None:
            self.pub_vrx[0].publish(Float64(data=float(left)))
            self.pub_vrx[1].publish(Float64(data=float(right)))

    def _decide(self, stamp: int, od: c.VesselOdometry, grid: c.FlowGrid, goal: tuple, flow) -> tuple:
        inp = StepInputs(stamp, grid.mean, grid.std, grid.origin, grid.resolution, od.x, od.y, od.yaw,
                         od.surge, od.yaw_rate, goal, flow, goal_stamp_ns=self.goal_stamp)
        left, right, _ = self.pilot.thrust(inp)
        return left, right

    def _on_restart(self, stamp: int) -> None:
        self.get_logger().info(f"odometry went back in time to t = {stamp / c.NS_PER_S:.3f} s: starting over")
        self.pairer = c.GridPairer()

    # ---- inputs -----------------------------------------------------------------------
    @staticmethod
    def _stamp_or_none(msg) -> int | None:
        try:
            return c.stamp_ns(msg)
        except c.ContractError:  # a stamp before time 0, nanosec out of range
            return None

    @guarded("odom callback")
    def _on_odom(self, msg) -> None:
        try:
            od = c.msg_to_odom(msg)
        except c.ContractError as e:
            self.sync.bad_odometry(self._stamp_or_none(msg), e, time.monotonic())
            return
        self.sync.odometry(od, time.monotonic())

    @guarded("flow/measured callback")
    def _on_flow(self, msg) -> None:
        stamp = self._stamp_or_none(msg)
        try:
            uv = c.msg_to_flow(msg, allow_nan=True)
            if stamp is None:
                raise c.ContractError("unreadable header stamp")
        except c.ContractError as e:
            self.sync.bad_input(stamp, "measured flow", e)
            return
        if uv[0] != uv[0]:                 # (NaN, NaN): the sensor has no sample for this stamp
            self.sync.no_sample(stamp)
        else:
            self.sync.measured_flow(stamp, uv)

    def _on_grid(self, grid: c.FlowGrid | None) -> None:
        if grid is not None:
            self.sync.grid(grid, time.monotonic())

    @guarded("flow/reconstruction callback")
    def _on_image(self, msg) -> None:
        try:
            self._on_grid(self.pairer.add_image(msg))
        except c.ContractError as e:
            self.sync.bad_input(self._stamp_or_none(msg), "reconstruction", e)

    @guarded("flow/reconstruction/info callback")
    def _on_info(self, msg) -> None:
        try:
            self._on_grid(self.pairer.add_info(msg))
        except c.ContractError as e:
            stamp = None
            try:
                stamp = c.ns_from_time(msg.map_load_time)
            except c.ContractError:  # a stamp too broken to read
                pass
            self.sync.bad_input(stamp, "reconstruction", e)

    @guarded("goal callback")
    def _on_goal(self, msg) -> None:
        try:
            goal = c.msg_to_goal(msg)
        except c.ContractError as e:
            self.sync.bad_goal(e)
            return
        self.get_logger().info(f"goal ({goal[0]:.2f}, {goal[1]:.2f}) m")
        self.goal_stamp = self._stamp_or_none(msg)
        self.sync.set_goal(goal)

    @guarded("goal_pose callback")
    def _on_goal_pose(self, msg) -> None:
        # a goal from RViz / Foxglove: on a real boat nothing else turns it into the latched goal (in a
        # simulated graph the thrusters node re-publishes it on goal, whose stamp stays the goal's stamp)
        try:
            goal = c.msg_to_goal_pose(msg)
        except c.ContractError as e:
            self.sync.bad_goal(e)
            return
        self.get_logger().info(f"goal_pose ({goal[0]:.2f}, {goal[1]:.2f}) m")
        self.goal_stamp = self._stamp_or_none(msg)       # the time left counts from when the goal was set
        self.sync.set_goal(goal)

    @guarded("map callback")
    def _on_map(self, msg) -> None:
        try:
            chart = Chart(*c.msg_to_chart(msg))
        except c.ContractError as e:
            self.faults["bad_map"] += 1
            self._warn("bad_map", f"rejected map (keeping the previous chart): {e}")
            return
        self.pilot.chart = chart
        self.get_logger().info(f"chart {chart.water.shape[1]} x {chart.water.shape[0]} cells at {chart.resolution} m, "
                               f"{100 * chart.water.mean():.1f} % water")

    @guarded("watchdog timer")
    def _on_watchdog(self) -> None:
        self.sync.tick(time.monotonic())

    def summary(self) -> str:
        return self.sync.summary()


def main(args=None) -> int:
    # any start-up error (e.g. PolicyLoadError) is one fatal line and exit code 1
    def before_destroy(n):
        n.diagnostics.publish()
        print(f"khalasi_policy: {n.summary()}", flush=True)

    return run_node(PolicyNode, "policy", fatal=(Exception,), fatal_code=1, args=args, before_destroy=before_destroy)


if __name__ == "__main__":
    sys.exit(main())
