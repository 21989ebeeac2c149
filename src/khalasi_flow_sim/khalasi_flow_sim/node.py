"""The flow sensor simulation node.

``python -m khalasi_flow_sim.node --ros-args -p flow:=double_gyre -p noise_std:=0.02 -p seed:=1``

For every ``odom`` message it samples the flow at the odometry pose and time
``t = stamp + time_offset`` (``time_offset`` is the episode's start phase, so
the graph and the env see the same flow) and publishes, stamped with the
odometry stamp:

* ``flow/true``: the flow the vessel physics uses; ``(NaN, NaN, 0)`` where
  there is no water (land, a cylinder, outside the flow's data), which the
  contract allows on this topic only, so the thrusters node ends the episode
  (collided / left the domain) instead of waiting for a sample that never
  comes;
* ``flow/measured``: the sensor's reading, true flow plus seeded Gaussian
  noise (``noise_std``), dropped with probability ``dropout`` (see
  :class:`khalasi_flow_sim.sensor.FlowSensor`: reproducible per stamp).  One
  message per odometry stamp: a dropped sample, a pose with no water and a
  failed flow evaluation are published as ``(NaN, NaN, 0)`` = "no sample for
  this stamp", so the GPR and the policy go on at once instead of waiting.

The ``flow`` parameter is a shipped flow name (``make_flow``), a NetCDF path,
or ``module:attribute`` naming a user's flow object (or a zero-argument
callable returning one) with ``bounds`` and ``velocity(x, y, t)``.

Faults (each counted on ``diagnostics`` as ``khalasi/flow_sim``, logged
rate-limited per kind; the node never dies of bad input):

* ``rejected_odom``: odometry the contract refuses (NaN / inf / implausible
  pose or twist, negative stamp, wrong frame): nothing is published;
* ``replayed_odom``: a stamp not newer than the last one (duplicate, out of
  order): answered again (the sensor is a function of stamp and pose);
* ``flow_errors``: the flow raised, or gave one NaN component or a speed above
  the contract's ``MAX_FLOW_SPEED``: ``flow/measured`` says "no sample", no
  ``flow/true`` (the thrusters node times out and holds the last flow).

Dropouts and dry poses are counted too (``dropouts``, ``dry_poses``).  With ``field_markers_period_s`` >
0 it also publishes the whole field as arrows on ``markers`` (namespace
``flow``) every that many seconds of node time (sim time under
``use_sim_time``).
"""
from __future__ import annotations

import importlib
import math
import sys

import numpy as np
from rclpy.node import Node

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import (STRICT_PARAMETER, FaultCounters, declare_parameter_table, frange, guarded,
                                        irange, run_node, strict_default)

from .chart_source import chart_within_limit
from .field import FlowError, check_flow, peak_speed
from .flows import make_flow
from .sensor import FlowSensor


def load_flow(spec: str):
    """A flow from a shipped name, a NetCDF path, or ``module:attribute``.

    ``attribute`` may be a flow object, a flow class or a zero-argument factory.
    """
    spec = str(spec)
    netcdf = spec.lower().endswith((".nc", ".nc4", ".netcdf", ".cdf"))
    if ":" in spec and not spec.startswith("family:") and not netcdf:
        mod_name, _, attr = spec.partition(":")
        try:
            obj = getattr(importlib.import_module(mod_name), attr)
        except (ImportError, AttributeError) as err:
            raise FlowError(f"flow {spec!r}: cannot import {attr!r} from {mod_name!r}: {err}") from None
        # a class or a factory is called; an object with ``velocity`` is the flow itself
        flow = obj() if isinstance(obj, type) or not hasattr(obj, "velocity") else obj
    else:
        flow = make_flow(spec)
    check_flow(flow)
    return flow



PARAMETERS = {
    "flow": ("single_cylinder", "flow name (make_flow), NetCDF path, or module:attribute of a user flow", None),
    "time_offset": (0.0, "s added to the odometry stamp to get the flow time (episode start phase)", None),
    "seed": (0, "seed of the sensor noise and dropout", irange(0, 2**31 - 1)),
    "noise_std": (0.0, "std of Gaussian noise on each measured component, m/s", frange(0.0, 100.0)),
    "dropout": (0.0, "probability that a measurement is lost (published as no sample)", frange(0.0, 1.0)),
    "field_markers_period_s": (0.0, "publish the whole field as arrows every this many s (0 = never)",
                               frange(0.0, 1e6)),
    "field_markers_spacing": (10.0, "arrow spacing of the field markers, m", frange(1e-3, 1e6)),
    "map_resolution": (1.0, "cell size of the chart published on map (latched, once), m; 0 = no map",
                       frange(0.0, 1e4)),
    "diagnostics_period": (1.0, "wall s between two diagnostics messages (when a counter changed)",
                           frange(0.01, 3600.0)),
    STRICT_PARAMETER[0]: (strict_default(), STRICT_PARAMETER[1], None),
}
FAULT_KEYS = ("rejected_odom", "replayed_odom", "flow_errors", "dry_poses", "dropouts")


class FlowSimNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("flow_sim", **kwargs)
        p = declare_parameter_table(self, PARAMETERS)
        if not math.isfinite(p["time_offset"]):
            raise ValueError(f"time_offset must be finite, got {p['time_offset']}")
        self.p = p
        self.get_logger().info(f"building flow {p['flow']!r} ...")
        self.flow = load_flow(p["flow"])
        self.sensor = FlowSensor(p["noise_std"], p["dropout"], p["seed"])
        self.time_offset = float(p["time_offset"])
        self.last_t = 0.0
        self.last_stamp = c.time_from_ns(0)
        self.last_stamp_ns = -1
        self.strict = bool(p["strict"])
        self.pub_true = c.make_publisher(self, c.FLOW_TRUE)
        self.pub_measured = c.make_publisher(self, c.FLOW_MEASURED)
        self.diagnostics = FaultCounters(self, FAULT_KEYS, p["diagnostics_period"],
                                         links={c.FLOW_TRUE: self.pub_true, c.FLOW_MEASURED: self.pub_measured})
        self.faults = self.diagnostics.counts
        self.pub_markers = c.make_publisher(self, c.MARKERS)
        self.sub_odom = c.make_subscription(self, c.ODOM, self._on_odom)
        if p["map_resolution"] > 0:
            self.pub_map = c.make_publisher(self, c.MAP)
            self._publish_map(float(p["map_resolution"]))
        if p["field_markers_period_s"] > 0:
            self.create_timer(p["field_markers_period_s"], self._publish_field)
        self.get_logger().info(
            f"flow {p['flow']!r} ready: bounds {tuple(float(b) for b in self.flow.bounds)}, time offset "
            f"{self.time_offset} s, noise {self.sensor.noise_std} m/s, dropout {self.sensor.dropout}, "
            f"seed {self.sensor.seed}")

    def _sample(self, x: float, y: float, t: float) -> tuple[float, float]:
        u, v = self.flow.velocity(np.array([x]), np.array([y]), t)
        return float(np.asarray(u).reshape(-1)[0]), float(np.asarray(v).reshape(-1)[0])

    def _no_sample(self, stamp) -> None:
        self.pub_measured.publish(c.flow_to_msg(stamp, math.nan, math.nan, allow_nan=True))

    # Each fault kind logs through its own call site, so rclpy's per-site throttle never hides one behind another.
    @guarded("odom callback")
    def _on_odom(self, msg) -> None:
        try:
            o = c.msg_to_odom(msg)
        except c.ContractError as err:
            self.faults["rejected_odom"] += 1
            self.get_logger().warn(f"rejected odom ({self.faults['rejected_odom']} so far): {err}",
                                   throttle_duration_sec=10.0)
            return
        if o.stamp_ns <= self.last_stamp_ns:
            self.faults["replayed_odom"] += 1
            self.get_logger().warn(f"odom stamped {o.stamp_ns} ns is not newer than {self.last_stamp_ns} ns "
                                   f"(duplicate or out of order): answered again", throttle_duration_sec=10.0)
        self.last_stamp_ns = max(self.last_stamp_ns, o.stamp_ns)
        t = o.t + self.time_offset
        self.last_t = t
        stamp = c.time_from_ns(o.stamp_ns)
        self.last_stamp = stamp
        try:
            u, v = self._sample(o.x, o.y, t)
            if math.isnan(u) != math.isnan(v):   # no water is both NaN; one alone is the flow's bug
                raise FlowError(f"one velocity component is NaN: ({u}, {v})")
            true_msg = c.flow_to_msg(stamp, u, v, allow_nan=True)   # refuses inf and implausible speeds
        except Exception as err:  # noqa: BLE001 - a user's flow may raise anything; the sensor must not die
            self.faults["flow_errors"] += 1
            self.get_logger().error(f"flow evaluation failed at ({o.x}, {o.y}, t={t}): {err!r}: no sample, "
                                    f"no flow/true ({self.faults['flow_errors']} so far)", throttle_duration_sec=10.0)
            self._no_sample(stamp)
            return
        if math.isnan(u):
            self.faults["dry_poses"] += 1
            self.get_logger().warn(f"no water at ({o.x:.2f}, {o.y:.2f}) m, t = {t} s: flow/true NaN, no sample "
                                   f"({self.faults['dry_poses']} such poses)", throttle_duration_sec=10.0)
            self.pub_true.publish(true_msg)
            self._no_sample(stamp)
            return
        self.pub_true.publish(true_msg)
        meas = self.sensor.measure(u, v, o.stamp_ns)
        if meas is None:
            self.faults["dropouts"] += 1
            self._no_sample(stamp)
            return
        try:
            meas_msg = c.flow_to_msg(stamp, *meas)
        except c.ContractError as err:   # noise pushed the reading past the plausibility bound
            self.faults["flow_errors"] += 1
            self.get_logger().error(f"measurement refused: {err}: no sample", throttle_duration_sec=10.0)
            self._no_sample(stamp)
            return
        self.pub_measured.publish(meas_msg)

    def _publish_map(self, resolution: float) -> None:
        """The flow's chart on ``map`` (latched: a late joiner, the policy node, still gets it).

        A domain too large for the contract's cell limit at ``resolution`` gets coarser cells (logged).
        """
        chart, used = chart_within_limit(self.flow, resolution, c.MAX_CHART_CELLS)
        if used > resolution:
            self.get_logger().warn(f"map: {resolution} m cells exceed {c.MAX_CHART_CELLS} over this domain; "
                                   f"using {used:.3g} m")
            resolution = used
        water = chart.water
        self.pub_map.publish(c.chart_to_msg(c.time_from_ns(0), chart.water, chart.origin, chart.resolution))
        self.get_logger().info(f"map: {water.shape[1]} x {water.shape[0]} cells at {resolution} m, "
                               f"{100 * water.mean():.1f} % water")

    @guarded("field markers timer")
    def _publish_field(self) -> None:
        x0, x1, y0, y1 = (float(b) for b in self.flow.bounds)
        s = self.p["field_markers_spacing"]
        xs = np.arange(x0 + 0.5 * s, x1, s)
        ys = np.arange(y0 + 0.5 * s, y1, s)
        xx, yy = np.meshgrid(xs, ys)
        try:
            u, v = self.flow.velocity(xx, yy, self.last_t)
            peak = peak_speed(self.flow)
        except Exception as err:  # noqa: BLE001 - a user's flow may raise anything
            self.faults["flow_errors"] += 1
            self.get_logger().error(f"field markers: flow evaluation failed: {err!r}", throttle_duration_sec=30.0)
            return
        self.pub_markers.publish(c.markers_msg([c.flow_arrows_marker(self.last_stamp, xx, yy, u, v,
                                                                     peak_speed=peak)]))


def main(args=None) -> int:
    return run_node(FlowSimNode, "flow_sim", fatal=(ValueError, FlowError), args=args,
                    before_destroy=lambda n: n.diagnostics.publish())


if __name__ == "__main__":
    sys.exit(main())
