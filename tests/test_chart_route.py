"""The chart route: the point a policy steers at when charted land blocks the line to its goal.

A boat that follows the waypoints gets round a headland with its clearance; in open water, on an all-water
chart and toward a goal the water does not reach the waypoint is the goal itself; the env and the policy
node's pilot put the same waypoint into the observation.
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from flows_for_tests import Headland, UniformFlow

from khalasi_flow_sim import Chart
from khalasi_policy.controllers import GoToGoalController
from khalasi_policy.env import EnvConfig, NavigationCore
from khalasi_policy.observation import ObservationConfig
from khalasi_policy.pilot import Pilot, StepInputs
from khalasi_policy.planning import ChartRoute

START, GOAL = (40.0, 30.0), (160.0, 30.0)        # either side of the headland (x 90-110, y 0-62)


def _follow(route, start, goal, lookahead=30.0, step=1.0, n=600):
    """A boat moving ``step`` m per step straight at each waypoint: its track (k, 2)."""
    p = np.array(start, dtype=float)
    track = [p.copy()]
    for _ in range(n):
        w = np.array(route.waypoint(*p, *goal, lookahead))
        d = np.hypot(*(w - p))
        p = p + (w - p) / d * min(step, d) if d > 0 else p
        track.append(p.copy())
        if np.hypot(*(p - goal)) < 0.5:
            break
    return np.array(track)


def test_a_boat_following_the_waypoints_rounds_the_headland_with_its_clearance():
    flow = Headland()
    route = ChartRoute(Chart.of_flow(flow, 1.0), clearance=4.0)
    track = _follow(route, START, GOAL)
    assert np.hypot(*(track[-1] - GOAL)) < 0.5                       # got there
    assert track[:, 1].max() > 62.0                                  # over the top of the headland
    assert np.all(flow.water(track[:, 0], track[:, 1]))              # never on land
    gap = route.clear_at(track[:, 0], track[:, 1])
    assert gap.min() >= 4.0 - route.cell, gap.min()                  # the clearance, to one planning cell (2 m)
    w = route.waypoint(*START, *GOAL, 30.0)
    assert w != GOAL and np.hypot(w[0] - START[0], w[1] - START[1]) <= 30.0 + np.sqrt(2) * route.cell   # one edge past


def test_open_water_all_water_and_unreachable_goals_give_the_goal():
    headland = ChartRoute(Chart.of_flow(Headland(), 1.0), clearance=4.0)
    assert headland.waypoint(20.0, 80.0, 180.0, 80.0, 30.0) == (180.0, 80.0)     # the line clears the headland
    calm = ChartRoute(Chart.of_flow(UniformFlow(bounds=(0.0, 200.0, 0.0, 100.0)), 1.0), clearance=4.0)
    assert calm.all_water and calm.waypoint(*START, *GOAL, 30.0) == GOAL
    # the chart's edge counts as dry, but a line inside the domain keeps the clearance its ends have
    assert headland.waypoint(20.0, 98.5, 80.0, 99.0, 30.0) == (80.0, 99.0)
    wall = ChartRoute(Chart.of_flow(Headland(box=(90.0, 110.0, 0.0, 100.0)), 1.0), clearance=4.0)
    assert wall.waypoint(*START, *GOAL, 30.0) == GOAL                # no water path: the policy's own goal


def test_the_route_length_is_the_water_still_to_cross():
    """ChartRoute.plan's remaining length: around the headland about the length a boat following the
    waypoints sails (the 8-connected planning grid's path is up to ~8 % longer than one that cuts its corners in
    sight, measured 153 against 143 m here), shrinking as it goes; the straight distance
    where the goal is in sight, on an all-water chart and toward a goal the water does not reach."""
    route = ChartRoute(Chart.of_flow(Headland(), 1.0), clearance=4.0)
    track = _follow(route, START, GOAL)
    sailed = np.hypot(*np.diff(track, axis=0).T)
    wx, wy, remaining = route.plan(*START, *GOAL, 30.0)
    assert (wx, wy) == route.waypoint(*START, *GOAL, 30.0)
    straight = np.hypot(GOAL[0] - START[0], GOAL[1] - START[1])
    assert remaining > straight + 20.0                                # over the headland's top, not through it
    assert sailed.sum() <= remaining < 1.08 * sailed.sum(), (remaining, sailed.sum())
    left = [route.plan(*p, *GOAL, 30.0)[2] for p in track[::20]]
    assert np.all(np.diff(left) < 0)                                  # the water still to cross shrinks
    for k in range(0, len(track) - 1, 40):                            # the waypoint is never farther than the goal
        assert route.plan(*track[k], *GOAL, 30.0)[2] >= np.hypot(*(track[k] - GOAL)) - 1e-9
    assert route.plan(20.0, 80.0, 180.0, 80.0, 30.0) == (180.0, 80.0, 160.0)         # in sight: straight
    calm = ChartRoute(Chart.of_flow(UniformFlow(bounds=(0.0, 200.0, 0.0, 100.0)), 1.0), clearance=4.0)
    assert calm.plan(*START, *GOAL, 30.0) == (*GOAL, straight)
    wall = ChartRoute(Chart.of_flow(Headland(box=(90.0, 110.0, 0.0, 100.0)), 1.0), clearance=4.0)
    assert wall.plan(*START, *GOAL, 30.0) == (*GOAL, straight)


def test_a_boat_closer_to_land_than_the_clearance_is_still_routed():
    route = ChartRoute(Chart.of_flow(Headland(), 1.0), clearance=8.0)
    track = _follow(route, (87.0, 30.0), GOAL)                        # 3 m off the headland's face
    assert np.hypot(*(track[-1] - GOAL)) < 0.5
    assert np.all(Headland().water(track[:, 0], track[:, 1]))


def test_a_route_needs_sane_settings():
    with pytest.raises(ValueError, match="lookahead"):
        ObservationConfig(chart=True, route_clearance=4.0, route_lookahead=0.0)
    with pytest.raises(ValueError, match="positive"):
        ChartRoute(Chart.of_flow(Headland(), 1.0), clearance=0.0)
    with pytest.raises(ValueError, match="route_remaining needs a route"):
        ObservationConfig(route_remaining=True)


def test_env_and_pilot_steer_at_the_same_waypoint():
    """... and observe the same remaining route length (observation.route_remaining), longer than the straight
    line while the headland is in the way."""
    flow = Headland(u=0.1)
    cfg = replace(EnvConfig(), observation=ObservationConfig(route_clearance=4.0, route_remaining=True))
    core = NavigationCore([flow], 1, cfg)
    core.reset([0], seeds=[0], start=[START], goal=[GOAL], yaw=[0.0])
    pilot = Pilot(GoToGoalController(), cfg)
    pilot.chart = Chart.of_flow(flow, cfg.chart_resolution)
    plain = EnvConfig()
    routed = longer = 0
    for k in range(120):
        ref = core.observe()
        mean, std = core.gpr.predict(core.state.x, core.state.y)
        st = core.state
        x, y = float(st.x[0]), float(st.y[0])
        inp = StepInputs(k, mean[0].transpose(1, 2, 0), std[0].transpose(1, 2, 0),
                         (x - 0.5 * cfg.gpr.extent, y - 0.5 * cfg.gpr.extent), cfg.gpr.resolution, x, y,
                         float(st.yaw[0]), float(st.surge[0]), float(st.yaw_rate[0]), tuple(core.goal[0]),
                         tuple(core.flow_measured[0]))
        mine = pilot.observation(inp)
        np.testing.assert_array_equal(mine["state"], ref["state"])
        np.testing.assert_array_equal(mine["grid"], ref["grid"])
        np.testing.assert_array_equal(mine["route_remaining"], ref["route_remaining"])
        longer += bool(ref["route_remaining"][0] > np.hypot(GOAL[0] - x, GOAL[1] - y) + 1.0)
        unrouted = Pilot(GoToGoalController(), plain).observation(inp)["state"]
        routed += not np.array_equal(unrouted[:, :2], ref["state"][:, :2])
        _, _, info = core.step(np.clip(GoToGoalController().act(ref), -1, 1))
        if info["status"][0] != 0:
            break
    assert routed > 50                                               # the headland was in the way
    assert longer > 50
    assert set(core.observe()) == {"grid", "state", "route_remaining"}
    bare = NavigationCore([flow], 1, replace(cfg, observation=ObservationConfig(route_clearance=4.0)))
    bare.reset([0], seeds=[0], start=[START], goal=[GOAL], yaw=[0.0])
    assert set(bare.observe()) == {"grid", "state"}                  # off by default: the key is not there


def test_shield_policy_routes_the_shipped_policy_without_a_shield(tmp_path, capsys):
    from khalasi_fixtures import load_script

    from khalasi_policy.policy import load_policy

    out = tmp_path / "routed.pt"
    assert load_script("shield_policy").main(["khalasi", str(out), "--no-shield", "--route", "8"]) == 0
    assert "unshielded, routed around land at 8.0 m" in capsys.readouterr().out
    shipped, routed = load_policy("khalasi"), load_policy(str(out))
    assert routed.sac_config == shipped.sac_config                   # no shield added
    assert routed.env_config.observation == replace(shipped.env_config.observation, route_clearance=8.0)
