"""The GPR flow-reconstruction node.

``python -m khalasi_gpr.node --ros-args -p use_sim_time:=true -p grid_size:=16``

Subscribes ``odom`` and ``flow/measured`` (and ``mission/status``) and
publishes, for every odometry stamp t_k, the reconstructed grid on
``flow/reconstruction`` (``32FC4``: vx, vy, std vx, std vy) with its geometry
on ``flow/reconstruction/info`` (sent first), both stamped t_k, as
:mod:`khalasi_msgs_py.contract` defines them.  As in the env, the measurement
stamped t_k is placed at the odometry pose of t_k and joins the sliding
window, and the grid is centred on that pose; a step without a usable
measurement (dropout, NaN/inf, malformed, or not there ``measurement_wait``
wall seconds after its odometry) gets the grid of the unchanged window (the
prior-only grid while the window is empty).  Late, repeated or out-of-order
samples and samples whose odometry never comes are dropped; odometry going
back in time (a replay restarting) empties the window.  The window carries
over from one episode to the next (a new goal is flown from where the boat
is, with what it has measured there); ``reset_on_episode_end:=true`` empties
it after a final ``mission/status`` instead, for a simulator that puts the
vessel back at a start pose (the thrusters node's ``on_end:=reset``).  Everything dropped is counted and
reported in a periodic log line (``report_period``); the node never dies of
bad input.  The pairing rules are :class:`khalasi_gpr.stream.ReconstructionStream`.
A ``flow/measured`` of ``(NaN, NaN)`` is the sensor's "no sample for this
stamp": that pose's grid goes out at once.  A pose that jumps more than
``max_pose_speed`` (default the contract's ``MAX_POSE_SPEED``, 50 m/s) from
the previous one keeps its sample out of the window.  The counters are
published on ``diagnostics`` (``khalasi/gpr``); an unexpected exception in a
callback is ``callback_errors`` (``strict``: a named failure, exit 3).

Parameters (read-only): ``t_limit``, ``grid_size``, ``extent`` (m),
``length_scale`` (m), ``signal_std`` and ``noise_std`` (m/s) as [vx, vy]
pairs (defaults: :class:`khalasi_gpr.GPRConfig`); ``measurement_wait``,
``pairing_timeout``, ``report_period`` (wall s), ``reset_on_episode_end``,
``blas_threads``.
"""
from __future__ import annotations

import math
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import (STRICT_PARAMETER, FaultCounters, declare_parameter_table, frange, guarded,
                                        irange, run_node, strict_default)

from .reconstructor import FlowReconstructor, GPRConfig
from .stream import ReconstructionStream




_DEF = GPRConfig()
# name: (default, description, range or None)
PARAMETERS = {
    "t_limit": (_DEF.t_limit, "samples in the sliding window", irange(1, 100_000)),
    "grid_size": (_DEF.grid_size, "cells per side of the agent-centred grid", irange(2, 4096)),
    "extent": (float(_DEF.extent), "side of the grid, m", frange(1e-3, 1e6)),
    "length_scale": (list(_DEF.length_scale), "RBF length scale [vx, vy], m (> 0)", None),
    "signal_std": (list(_DEF.signal_std), "prior std [vx, vy], m/s (> 0)", None),
    "noise_std": (list(_DEF.noise_std), "measurement noise std [vx, vy], m/s (> 0)", None),
    "measurement_wait": (0.25, "wall s to wait for a pose's measurement before publishing without it",
                         frange(0.0, 60.0)),
    "pairing_timeout": (2.0, "wall s a measurement may wait for its odometry before it is dropped",
                        frange(0.0, 3600.0)),
    "report_period": (10.0, "wall s between two counter log lines (when something changed)", frange(0.1, 86400.0)),
    "speed_image": (True, "also publish the mean speed as an rgb8 image (flow/reconstruction/speed) for viewers",
                    None),
    "speed_image_max": (1.0, "m/s at the top of the speed image's colour scale", frange(1e-6, 1e3)),
    "reset_on_episode_end": (False, "empty the window after a final mission/status (for a simulator that "
                             "puts the vessel back at a start pose; default: the window carries over)", None),
    "refit_every": (0, "re-fit the hyperparameters by marginal likelihood every K samples (0 = fixed, as trained)",
                    irange(0, 1_000_000)),
    "blas_threads": (1, "BLAS threads for the reconstruction (threadpoolctl); 0 = leave as is", irange(0, 256)),
    "max_pose_speed": (c.MAX_POSE_SPEED, "m/s over ground two consecutive poses may imply; a jump beyond it keeps "
                       "that pose's sample out of the window", frange(1e-3, 1e6)),
    "diagnostics_period": (1.0, "wall s between two diagnostics messages (when a counter changed)",
                           frange(0.01, 3600.0)),
    STRICT_PARAMETER[0]: (strict_default(), STRICT_PARAMETER[1], None),
}


class GPRNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("gpr", **kwargs)
        p = declare_parameter_table(self, PARAMETERS)
        for name in ("length_scale", "signal_std", "noise_std"):
            if len(p[name]) not in (1, 2):
                raise ValueError(f"{name} must be [value] or [vx, vy], got {list(p[name])}")
        self.config = GPRConfig(t_limit=p["t_limit"], grid_size=p["grid_size"], extent=p["extent"],
                                length_scale=tuple(p["length_scale"]), signal_std=tuple(p["signal_std"]),
                                noise_std=tuple(p["noise_std"]))
        if p["blas_threads"] > 0:
            try:
                from threadpoolctl import threadpool_limits  # ships with scikit-learn
                self._blas_limit = threadpool_limits(limits=int(p["blas_threads"]))
            except ImportError:
                self.get_logger().warn("threadpoolctl is not installed: BLAS threads left as they are")
        self.stream = ReconstructionStream(FlowReconstructor(self.config, refit_every=p["refit_every"]),
                                           p["measurement_wait"], p["pairing_timeout"],
                                           max_pose_speed=p["max_pose_speed"])
        self.strict = bool(p["strict"])
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pub_info = c.make_publisher(self, c.FLOW_RECONSTRUCTION_INFO)
        self.pub_image = c.make_publisher(self, c.FLOW_RECONSTRUCTION)
        self.diagnostics = FaultCounters(self, (), p["diagnostics_period"], counts=self.stream.counts,
                                         links={c.FLOW_RECONSTRUCTION: self.pub_image,
                                                c.FLOW_RECONSTRUCTION_INFO: self.pub_info})
        self.faults = self.stream.counts
        self.pub_speed = c.make_publisher(self, c.FLOW_SPEED_IMAGE) if p["speed_image"] else None
        self.speed_max = float(p["speed_image_max"])
        self.sub_odom = c.make_subscription(self, c.ODOM, self._on_odom)
        self.sub_flow = c.make_subscription(self, c.FLOW_MEASURED, self._on_flow)
        if p["reset_on_episode_end"]:
            self.sub_status = c.make_subscription(self, c.MISSION_STATUS, self._on_status)
        poll = max(0.005, min(0.05, p["measurement_wait"] / 4))
        self.create_timer(poll, self._on_poll, clock=self.steady)
        self.create_timer(p["report_period"], self._report, clock=self.steady)
        self._reported = None
        cfg = self.config
        self.get_logger().info(
            f"GPR ready: {cfg.grid_size}x{cfg.grid_size} grid over {cfg.extent:g} m, t_limit {cfg.t_limit}, "
            f"length scale {cfg.length_scale} m, signal std {cfg.signal_std} m/s, noise std {cfg.noise_std} m/s, "
            f"measurement wait {p['measurement_wait']} s")

    def _now(self) -> float:
        return self.steady.now().nanoseconds / c.NS_PER_S

    # ---- callbacks: bad input is counted (diagnostics) and logged; a bug is guarded ------
    @guarded("odom callback")
    def _on_odom(self, msg) -> None:
        try:
            od = c.msg_to_odom(msg)
        except c.ContractError as err:
            self.stream.on_bad_odometry()
            self.get_logger().warn(f"rejected odom: {err}", throttle_duration_sec=5.0)
            return
        before = self.stream.counts["time_resets"], self.stream.counts["pose_jumps"]
        updates = self.stream.on_odometry(od.stamp_ns, od.x, od.y, self._now())
        if self.stream.counts["time_resets"] != before[0]:
            self.get_logger().info(f"odometry went back in time to {od.t:.3f} s: window emptied")
        if self.stream.counts["pose_jumps"] != before[1]:
            self.get_logger().warn(f"pose ({od.x}, {od.y}) at {od.t:.3f} s jumped beyond "
                                   f"{self.stream.max_pose_speed} m/s from the previous one: its sample stays out "
                                   "of the window", throttle_duration_sec=5.0)
        self._publish(updates)

    @guarded("flow/measured callback")
    def _on_flow(self, msg) -> None:
        stamp = self._stamp(msg)
        try:
            u, v = c.msg_to_flow(msg, allow_nan=True)
        except c.ContractError as err:
            vec = msg.vector
            kind = "non_finite" if not all(map(math.isfinite, (vec.x, vec.y, vec.z))) else "malformed"
            self.get_logger().warn(f"dropped measurement ({kind}): {err}", throttle_duration_sec=5.0)
            self._publish(self.stream.on_bad_measurement(stamp, kind, self._now()))
            return
        if stamp is None:
            self.get_logger().warn("dropped measurement with an unreadable stamp", throttle_duration_sec=5.0)
            self._publish(self.stream.on_bad_measurement(None, "malformed"))
            return
        if math.isnan(u):                # (NaN, NaN): the sensor has no sample for this stamp
            self._publish(self.stream.on_no_sample(stamp, self._now()))
            return
        self._publish(self.stream.on_measurement(stamp, u, v, self._now()))

    @guarded("mission/status callback")
    def _on_status(self, msg) -> None:
        try:
            st = c.msg_to_status(msg)
            stamp = c.stamp_ns(msg)
        except c.ContractError as err:
            self.stream.counts["bad_status"] += 1
            self.get_logger().warn(f"ignored malformed mission/status: {err}", throttle_duration_sec=5.0)
            return
        if st.done:
            self.stream.mark_episode_end(stamp)

    @guarded("poll timer")
    def _on_poll(self) -> None:
        self._publish(self.stream.poll(self._now()))

    # ---- output ---------------------------------------------------------------------------
    @staticmethod
    def _stamp(msg) -> int | None:
        try:
            return c.stamp_ns(msg)
        except c.ContractError:
            return None

    def _publish(self, updates) -> None:
        for g in updates:
            info_msg = image = None
            try:
                image, info_msg = c.grid_to_msg(g.mean.transpose(1, 2, 0), g.std.transpose(1, 2, 0), (g.cx, g.cy),
                                                self.config.resolution, c.time_from_ns(g.stamp_ns))
            except c.ContractError as err:
                self.stream.counts["encode_errors"] += 1
                self.get_logger().error(f"cannot encode the grid for t = {g.stamp_ns / c.NS_PER_S:.3f} s: {err}",
                                        throttle_duration_sec=5.0)
                continue
            self.pub_info.publish(info_msg)
            self.pub_image.publish(image)
            if self.pub_speed is not None:
                self.pub_speed.publish(c.speed_image_msg(image.header.stamp, g.mean.transpose(1, 2, 0),
                                                         self.speed_max))

    def _report(self) -> None:
        counts = dict(self.stream.counts)
        if counts == self._reported:
            return
        self._reported = counts
        dropped = {k: counts[k] for k in ("non_finite", "malformed", "out_of_order", "no_odometry", "bad_odometry",
                                          "duplicate_odometry")}
        self.get_logger().info(
            f"grids={counts['grids']} samples={counts['samples']} no_measurement={counts['no_measurement']} "
            f"window={len(self.stream.rec)} dropped: " + " ".join(f"{k}={v}" for k, v in dropped.items())
            + f" resets: time={counts['time_resets']} episode={counts['episode_resets']}")


def main(args=None) -> int:
    def before_destroy(n):
        n.diagnostics.publish()
        n._report()

    return run_node(GPRNode, "gpr", fatal=(ValueError,), args=args, before_destroy=before_destroy)


if __name__ == "__main__":
    sys.exit(main())
