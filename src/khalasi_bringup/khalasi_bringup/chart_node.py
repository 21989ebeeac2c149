"""The chart node: a boat's chart on the ``map`` topic, without a simulator.

``python -m khalasi_bringup.chart_node --ros-args -r __ns:=/boat1 -p chart:=harbour.yaml``

Publishes the chart from ``chart`` (:func:`khalasi_flow_sim.chart_source.load_chart`: a map_server YAML map,
or the land mask of a NetCDF / Zarr current product at ``resolution`` m) once on ``map``
(nav_msgs/OccupancyGrid, reliable, transient local: a policy node started later still gets it), the
map-server convention the policy node reads for a chart-aware or routed policy.  On a real boat it takes the
place of the flow sim's map; in simulation the flow sim node publishes its flow's own.  An unreadable chart is
a one-line error and exit code 2.  (It lives in bringup, beside the recorder: a map source is not one of the
cores, each of which has exactly one node.)
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.node_utils import declare_parameter_table, frange, run_node

from khalasi_flow_sim import FlowError
from khalasi_flow_sim.chart_source import ChartSourceError, load_chart

PARAMETERS = {
    "chart": ("", "map_server YAML, or a NetCDF / Zarr current product (its land mask)", None),
    "resolution": (1.0, "cell size for a product's land mask, m (a YAML map has its own)", frange(1e-3, 1e4)),
}


class ChartNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("chart", **kwargs)
        p = declare_parameter_table(self, PARAMETERS)
        if not p["chart"]:
            raise ChartSourceError("chart: set the chart parameter (-p chart:=map.yaml or a NetCDF path)")
        chart = load_chart(p["chart"], p["resolution"], max_cells=c.MAX_CHART_CELLS)
        h, w = chart.water.shape
        if h * w > c.MAX_CHART_CELLS:
            raise ChartSourceError(f"chart {p['chart']!r}: {w} x {h} cells exceed the map contract's "
                                   f"{c.MAX_CHART_CELLS}; use a coarser map")
        self.chart = chart
        self.pub_map = c.make_publisher(self, c.MAP)
        self.pub_map.publish(c.chart_to_msg(c.time_from_ns(0), chart.water, chart.origin, chart.resolution))
        self.get_logger().info(f"map from {p['chart']}: {w} x {h} cells at {chart.resolution:g} m from "
                               f"({chart.origin[0]:g}, {chart.origin[1]:g}), {100 * chart.water.mean():.1f} % water")


def main(args=None) -> int:
    return run_node(ChartNode, "chart", fatal=(ValueError, FlowError), args=args)


if __name__ == "__main__":
    sys.exit(main())
