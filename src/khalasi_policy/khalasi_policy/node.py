"""The policy node: reconstruction + odometry + measured flow + goal -> stamped thrust command.

    python -m khalasi_policy.node --ros-args -p policy:=khalasi -p use_sim_time:=true

Subscribes ``flow/reconstruction`` (+ ``flow/reconstruction/info``), ``odom``,
``flow/measured`` and ``goal``; publishes ``thrust/command`` (N, left/right)
stamped with the stamp it answers.  Every odometry stamp gets exactly one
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
kind (``warn_period``).  The node never raises out of a callback.

Parameters: ``policy`` (a shipped name, a policy file, or the reference
controllers ``go_to_goal`` / ``drift``), ``input_timeout``,
``measurement_wait``, ``max_age``, ``centre_tolerance``, ``warn_period``,
``torch_threads``.
"""
from __future__ import annotations

import sys
import time
from collections import Counter, OrderedDict

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import run_node

from .pilot import InputError, Pilot, StepInputs, load_controller

PENDING_LIMIT = 200   # stamps of buffered inputs kept per stream


def _bounded_put(d: OrderedDict, key, value, limit: int = PENDING_LIMIT) -> None:
    d[key] = value
    d.move_to_end(key)
    while len(d) > limit:
        d.popitem(last=False)


class PolicyNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("policy", **kwargs)

        def fp(lo, hi):
            return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]

        self.declare_parameter("policy", "khalasi", ParameterDescriptor(
            description="shipped policy name (khalasi, naive), a policy .pt file, or go_to_goal / drift"))
        self.declare_parameter("input_timeout", 1.0, ParameterDescriptor(
            description="wall s after an odometry message before its stamp is answered with zero thrust",
            floating_point_range=fp(0.01, 600.0)))
        self.declare_parameter("measurement_wait", 0.2, ParameterDescriptor(
            description="wall s to wait for the measured flow after the grid before treating it as dropped",
            floating_point_range=fp(0.0, 60.0)))
        self.declare_parameter("max_age", 1.0, ParameterDescriptor(
            description="inputs more than this many s (message time) behind the newest odometry are dropped",
            floating_point_range=fp(0.0, 1e6)))
        self.declare_parameter("centre_tolerance", 0.01, ParameterDescriptor(
            description="m; the grid centre must be this close to the vessel", floating_point_range=fp(0.0, 1e3)))
        self.declare_parameter("warn_period", 5.0, ParameterDescriptor(
            description="s between two warnings of the same kind", floating_point_range=fp(0.0, 3600.0)))
        self.declare_parameter("torch_threads", 1, ParameterDescriptor(
            description="torch intra-op threads", integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        self.input_timeout = float(gp("input_timeout"))
        self.measurement_wait = float(gp("measurement_wait"))
        self.max_age_ns = int(float(gp("max_age")) * c.NS_PER_S)
        self.warn_period = float(gp("warn_period"))

        import torch
        torch.set_num_threads(int(gp("torch_threads")))
        spec = str(gp("policy"))
        controller, env_cfg, label = load_controller(spec)   # PolicyLoadError -> main reports, exit 1
        self.pilot = Pilot(controller, env_cfg, float(gp("centre_tolerance")))
        self.get_logger().info(f"policy {label}: grid {env_cfg.gpr.grid_size} x {env_cfg.gpr.grid_size} "
                               f"over {env_cfg.gpr.extent} m, max thrust {env_cfg.vessel.max_thrust} N")

        self.pairer = c.GridPairer()
        self.odoms: OrderedDict[int, c.VesselOdometry] = OrderedDict()
        self.odom_arrival: OrderedDict[int, float] = OrderedDict()
        self.flows: OrderedDict[int, tuple] = OrderedDict()
        self.grids: OrderedDict[int, c.FlowGrid] = OrderedDict()
        self.grid_arrival: OrderedDict[int, float] = OrderedDict()
        self.bad: OrderedDict[int, str] = OrderedDict()
        self.goal: tuple | None = None
        self.goal_bad: str | None = None
        self.newest_odom = -1
        self.last_answered = -1
        self.last_odom_wall = None
        self.stopped_zero_sent = False
        self.last_command = (0.0, 0.0)
        self.counts: Counter = Counter()
        self._last_warn: dict[str, float] = {}
        self._suppressed: Counter = Counter()

        self.pub = c.make_publisher(self, c.THRUST_COMMAND)
        self.subs = [
            c.make_subscription(self, c.ODOM, self._on_odom),
            c.make_subscription(self, c.FLOW_MEASURED, self._on_flow),
            c.make_subscription(self, c.FLOW_RECONSTRUCTION, self._on_image),
            c.make_subscription(self, c.FLOW_RECONSTRUCTION_INFO, self._on_info),
            c.make_subscription(self, c.GOAL, self._on_goal),
        ]
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watchdog = self.create_timer(0.05, self._on_watchdog, clock=self.steady)

    # ---- logging ----------------------------------------------------------------------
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

    # ---- inputs -----------------------------------------------------------------------
    @staticmethod
    def _stamp_or_none(msg) -> int | None:
        try:
            return c.stamp_ns(msg)
        except Exception:  # noqa: BLE001 - a header too broken to read
            return None

    def _mark_bad(self, stamp: int | None, kind: str, err: Exception) -> None:
        self.counts[f"bad_{kind}"] += 1
        self._warn(f"bad_{kind}", f"malformed {kind}: {err}")
        if stamp is not None:
            _bounded_put(self.bad, stamp, f"malformed {kind}: {err}")
            self._try(stamp)

    def _on_odom(self, msg) -> None:
        stamp = self._stamp_or_none(msg)
        self.last_odom_wall = time.monotonic()
        self.stopped_zero_sent = False
        try:
            od = c.msg_to_odom(msg)
        except c.ContractError as e:
            if stamp is not None:
                _bounded_put(self.odom_arrival, stamp, time.monotonic())
                self.newest_odom = max(self.newest_odom, stamp)
            self._mark_bad(stamp, "odometry", e)
            return
        if od.stamp_ns < self.newest_odom:
            self._restart(od.stamp_ns)
        _bounded_put(self.odoms, od.stamp_ns, od)
        _bounded_put(self.odom_arrival, od.stamp_ns, time.monotonic())
        self.newest_odom = max(self.newest_odom, od.stamp_ns)
        self._try(od.stamp_ns)
        self._drop_superseded()

    def _restart(self, stamp: int) -> None:
        """Odometry went back in time (a new run, a replay restarting): forget everything but the goal."""
        self.get_logger().info(f"odometry went back in time to t = {stamp / c.NS_PER_S:.3f} s: starting over")
        self.counts["restarts"] += 1
        for d in (self.odoms, self.odom_arrival, self.flows, self.grids, self.grid_arrival, self.bad):
            d.clear()
        self.pairer = c.GridPairer()
        self.newest_odom = -1
        self.last_answered = -1

    def _on_flow(self, msg) -> None:
        stamp = self._stamp_or_none(msg)
        try:
            uv = c.msg_to_flow(msg)
            if stamp is None:
                raise c.ContractError("unreadable header stamp")
        except c.ContractError as e:
            self._mark_bad(stamp, "measured flow", e)
            return
        _bounded_put(self.flows, stamp, uv)
        self._try(stamp)

    def _on_grid(self, grid: c.FlowGrid | None) -> None:
        if grid is None:
            return
        _bounded_put(self.grids, grid.stamp_ns, grid)
        _bounded_put(self.grid_arrival, grid.stamp_ns, time.monotonic())
        self._try(grid.stamp_ns)

    def _on_image(self, msg) -> None:
        try:
            self._on_grid(self.pairer.add_image(msg))
        except c.ContractError as e:
            self._mark_bad(self._stamp_or_none(msg), "reconstruction", e)

    def _on_info(self, msg) -> None:
        try:
            self._on_grid(self.pairer.add_info(msg))
        except c.ContractError as e:
            stamp = None
            try:
                stamp = c.ns_from_time(msg.map_load_time)
            except Exception:  # noqa: BLE001
                pass
            self._mark_bad(stamp, "reconstruction", e)

    def _on_goal(self, msg) -> None:
        try:
            self.goal = c.msg_to_goal(msg)
            self.goal_bad = None
            self.get_logger().info(f"goal ({self.goal[0]:.2f}, {self.goal[1]:.2f}) m")
        except c.ContractError as e:
            self.goal = None
            self.goal_bad = str(e)
            self.counts["bad_goal"] += 1
            self._warn("bad_goal", f"malformed goal, flying zero thrust until a valid one comes: {e}")
            return
        for stamp in list(self.odoms):
            self._try(stamp)

    # ---- decisions ---------------------------------------------------------------------
    def _answered(self, stamp: int) -> bool:
        return stamp <= self.last_answered

    def _publish(self, stamp: int, left: float, right: float, kind: str) -> None:
        self.pub.publish(c.thrust_to_msg(c.time_from_ns(stamp), left, right))
        self.last_command = (left, right)
        self.last_answered = max(self.last_answered, stamp)
        self.counts[kind] += 1
        for d in (self.odoms, self.odom_arrival, self.flows, self.grids, self.grid_arrival, self.bad):
            for k in [k for k in d if k <= stamp]:
                del d[k]

    def _zero(self, stamp: int, reason: str, kind: str) -> None:
        self._warn(kind, f"zero thrust for t = {stamp / c.NS_PER_S:.3f} s: {reason}")
        self._publish(stamp, 0.0, 0.0, "zero_" + kind)

    def _try(self, stamp: int | None, timed_out: bool = False) -> None:
        """Answer ``stamp`` if its inputs are complete (or it must be zeroed); else wait."""
        if stamp is None or self._answered(stamp):
            return
        if stamp not in self.odom_arrival:
            return                                   # no odometry yet: nothing to answer
        if self.newest_odom - stamp > self.max_age_ns:
            self.counts["dropped_old"] += 1
            self._warn("old", f"inputs for t = {stamp / c.NS_PER_S:.3f} s are more than "
                              f"{self.max_age_ns / c.NS_PER_S} s behind the newest odometry: dropped")
            return
        if stamp in self.bad:
            self._zero(stamp, self.bad[stamp], "bad_input")
            return
        if self.goal_bad is not None:
            self._zero(stamp, f"malformed goal: {self.goal_bad}", "bad_input")
            return
        od, grid, flow = self.odoms.get(stamp), self.grids.get(stamp), self.flows.get(stamp)
        if od is None or grid is None or self.goal is None or (flow is None and not timed_out):
            return
        inp = StepInputs(stamp, grid.mean, grid.std, grid.origin, grid.resolution, od.x, od.y, od.yaw,
                         od.surge, od.yaw_rate, self.goal, flow)
        try:
            left, right, _ = self.pilot.thrust(inp)
        except InputError as e:
            self._zero(stamp, str(e), "mismatch")
            return
        except Exception as e:  # noqa: BLE001 - the policy itself failed: never crash, never hold thrust
            self._zero(stamp, f"policy error {type(e).__name__}: {e}", "policy_error")
            return
        if flow is None:
            self.counts["flow_dropped"] += 1
            self._warn("flow_dropped", f"no measured flow for t = {stamp / c.NS_PER_S:.3f} s: "
                                       "using the reconstruction at the vessel")
        self._publish(stamp, left, right, "policy")

    def _drop_superseded(self) -> None:
        for d in (self.odoms, self.odom_arrival, self.flows, self.grids, self.grid_arrival, self.bad):
            for k in [k for k in d if self.newest_odom - k > self.max_age_ns]:
                if d is self.odom_arrival and not self._answered(k):
                    self.counts["dropped_old"] += 1
                del d[k]

    def _missing(self, stamp: int) -> str:
        miss = [name for name, ok in (("odometry", stamp in self.odoms), ("reconstruction", stamp in self.grids),
                                      ("goal", self.goal is not None), ("measured flow", stamp in self.flows))
                if not ok]
        return "no " + ", no ".join(miss) if miss else "incomplete inputs"

    def _on_watchdog(self) -> None:
        try:
            now = time.monotonic()
            for stamp in list(self.grid_arrival):
                if (not self._answered(stamp) and stamp not in self.flows
                        and now - self.grid_arrival.get(stamp, now) >= self.measurement_wait):
                    self._try(stamp, timed_out=True)
            for stamp, t_arr in list(self.odom_arrival.items()):
                if self._answered(stamp) or stamp not in self.odom_arrival:
                    continue
                if now - t_arr >= self.input_timeout:
                    self._zero(stamp, f"{self._missing(stamp)} after {self.input_timeout} s", "missing_input")
            if (self.last_odom_wall is not None and not self.stopped_zero_sent and self.last_answered >= 0
                    and self.last_command != (0.0, 0.0) and now - self.last_odom_wall >= self.input_timeout):
                self.stopped_zero_sent = True
                self._warn("odom_stopped", f"no odometry for {self.input_timeout} s: zero thrust")
                self.pub.publish(c.thrust_to_msg(c.time_from_ns(self.last_answered), 0.0, 0.0))
                self.last_command = (0.0, 0.0)
                self.counts["zero_stopped"] += 1
        except Exception as e:  # noqa: BLE001 - the watchdog must keep running
            self._warn("watchdog", f"watchdog error {type(e).__name__}: {e}")

    def summary(self) -> str:
        return ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items())) or "no commands"


def main(args=None) -> int:
    # any start-up error (e.g. PolicyLoadError) is one fatal line and exit code 1
    return run_node(PolicyNode, "policy", fatal=(Exception,), fatal_code=1, args=args,
                    before_destroy=lambda n: print(f"khalasi_policy: {n.summary()}", flush=True))


if __name__ == "__main__":
    sys.exit(main())
