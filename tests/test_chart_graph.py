"""A policy that sees the chart and the time left, routed round the land, flies the same episode through the ROS
graph as in the env.

The flow sim publishes its flow's chart on ``map`` (latched) and the policy node samples it at the
grid's cells, the env the same raster of the same flow; the time left counts from the goal's stamp
in the node and from the episode's first step in the env; the chart route's waypoint is planned on the
``map`` topic's raster in the node and on the flow's in the env.  An untrained CNN on a procedural world
with an island in view makes every one of these inputs matter for the actions.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from khalasi_fixtures import untrained_policy_file

from khalasi_bringup import mission
from khalasi_bringup.analysis import load_series
from khalasi_flow_sim import Chart, make_flow
from khalasi_msgs_py.testing import isolated_ros_env
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.observation import ObservationConfig
from khalasi_policy.pilot import load_controller
from khalasi_policy.planning import ChartRoute

FLOW, SEED, STEPS = "family:11", 0, 400

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_chart_and_time_left_policy_graph_equals_env(tmp_path):
    obs = ObservationConfig(chart=True, time_left=True, route_clearance=8.0)
    pfile = untrained_policy_file(tmp_path / "wide.pt", 0, obs, STEPS)
    controller, cfg, _ = load_controller(str(pfile))
    flow = make_flow(FLOW)
    (env,) = evaluate_controller(controller, flow, cfg.layout, 1, SEED, cfg, trajectories=True)
    traj = np.array(env["trajectory"])
    chart = Chart.of_flow(flow, cfg.chart_resolution)
    off = cfg.gpr.offsets()
    shore_in_view = [(~chart.water_at(*np.meshgrid(x + off, y + off))).any() for x, y, *_ in traj]
    assert sum(shore_in_view) > 50                       # the chart channel is not all water
    route, goal = ChartRoute(chart, obs.route_clearance, obs.route_cell), tuple(env["goal"])
    routed = [route.waypoint(x, y, *goal, obs.route_lookahead) != goal for x, y, *_ in traj]
    assert sum(routed) > 100                             # land blocks the line to the goal: the route steers
    assert env["status"] == "timed_out" and env["steps"] == STEPS   # the time left runs down to 0
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        (res,) = mission.run_mission(FLOW, SEED, None, 1, tmp_path / "run", str(pfile), progress=False,
                                     echo=lambda *a: None)
    assert (res.state, res.steps) == (env["status"], env["steps"])
    od = load_series(res.bag).odom
    dpos = np.hypot(od[:, 1] - traj[:, 0], od[:, 2] - traj[:, 1])
    assert dpos.max() < 1e-3, dpos.max()
    assert res.thrust_impulse == pytest.approx(env["thrust_impulse"], rel=1e-6)
