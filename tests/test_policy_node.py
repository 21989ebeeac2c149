"""The policy node: the env's observation exactly, zero thrust on missing / bad inputs, never a crash."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from khalasi_fixtures import untrained_policy_file

from khalasi_flow_sim import make_flow
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_publishers, wait_for_subscribers
from khalasi_policy.controllers import GoToGoalController
from khalasi_policy.env import EnvConfig, NavigationCore
from khalasi_policy.pilot import InputError, Pilot, StepInputs, load_controller


def _core(seed=0):
    core = NavigationCore([make_flow("double_gyre")], 1, EnvConfig())
    core.reset([0], seeds=[seed])
    return core


def _inputs(core, stamp_ns=0, wire=False, flow=True):
    """The inputs of the core's current step, as the node gets them (float32 grid when ``wire``)."""
    mean, std = core.gpr.predict(core.state.x, core.state.y)
    m, s = mean[0].transpose(1, 2, 0), std[0].transpose(1, 2, 0)
    x, y = float(core.state.x[0]), float(core.state.y[0])
    if wire:
        img, info = c.grid_to_msg(m, s, (x, y), core.cfg.gpr.resolution, c.time_from_ns(stamp_ns))
        g = c.msg_to_grid(img, info)
        m, s, origin, res = g.mean, g.std, g.origin, g.resolution
    else:
        res = core.cfg.gpr.resolution
        origin = (x - 0.5 * core.cfg.gpr.extent, y - 0.5 * core.cfg.gpr.extent)
    st = core.state
    return StepInputs(stamp_ns, m, s, origin, res, x, y, float(st.yaw[0]), float(st.surge[0]), float(st.yaw_rate[0]),
                      tuple(core.goal[0]), tuple(core.flow_measured[0]) if flow else None)


def test_pilot_builds_exactly_the_envs_observation():
    core = _core(3)
    pol, cfg, _ = load_controller("go_to_goal")
    pilot = Pilot(pol, cfg)
    for k in range(25):
        ref = core.observe()
        mine = pilot.observation(_inputs(core, k))
        np.testing.assert_array_equal(mine["grid"], ref["grid"])
        np.testing.assert_array_equal(mine["state"], ref["state"])
        # through the float32 wire: the state vector only differs in the gradient terms, by float32 rounding
        wired = pilot.observation(_inputs(core, k, wire=True))
        np.testing.assert_array_equal(wired["state"][:, :6], ref["state"][:, :6])
        np.testing.assert_array_equal(wired["state"][:, 8:], ref["state"][:, 8:])
        np.testing.assert_allclose(wired["state"], ref["state"], rtol=0, atol=1e-5)
        np.testing.assert_allclose(wired["grid"], ref["grid"], rtol=1e-6, atol=1e-6)
        left, right, a = pilot.thrust(_inputs(core, k, wire=True))
        np.testing.assert_array_equal(a, np.clip(GoToGoalController().act(ref), -1, 1)[0])
        _, _, info = core.step(a[None])
        assert (left, right) == tuple(info["thrust"][0])


def test_pilot_refuses_grids_the_policy_was_not_trained_on():
    core = _core()
    pilot = Pilot(*load_controller("go_to_goal")[:2])
    good = _inputs(core)
    half = dict(good.__dict__)
    half.update(mean=good.mean[:8, :8], std=good.std[:8, :8])
    with pytest.raises(InputError, match="16 x 16"):
        pilot.thrust(StepInputs(**half))
    coarse = dict(good.__dict__, resolution=8.0)
    with pytest.raises(InputError, match="resolution"):
        pilot.thrust(StepInputs(**coarse))
    shifted = dict(good.__dict__, origin=(good.origin[0] + 3.0, good.origin[1]))
    with pytest.raises(InputError, match="from the vessel"):
        pilot.thrust(StepInputs(**shifted))
    # a dropped flow sample falls back to the reconstruction at the vessel
    dropped = pilot.observation(_inputs(core, flow=False))
    assert np.all(np.isfinite(dropped["state"]))


class Driver:
    """Plays GPR + thrusters + flow sensor towards a policy node under test."""

    def __init__(self, ros):
        self.ros = ros
        names = (c.ODOM, c.FLOW_MEASURED, c.GOAL, c.FLOW_RECONSTRUCTION, c.FLOW_RECONSTRUCTION_INFO)
        self.pubs = {n: c.make_publisher(ros.node, n) for n in names}
        self.got = []
        self.sub = c.make_subscription(ros.node, c.THRUST_COMMAND,
                                       lambda m: self.got.append((c.stamp_ns(m), c.msg_to_thrust(m))))

    def matched(self, timeout=60):
        return (all(wait_for_subscribers(p, 1, timeout) for p in self.pubs.values())
                and wait_for_publishers(self.sub, 1, timeout))

    def send(self, stamp_ns, odom=None, flow=None, grid=None):
        if odom is not None:
            self.pubs[c.ODOM].publish(odom)
        if flow is not None:
            self.pubs[c.FLOW_MEASURED].publish(flow)
        if grid is not None:
            img, info = grid
            self.pubs[c.FLOW_RECONSTRUCTION_INFO].publish(info)
            self.pubs[c.FLOW_RECONSTRUCTION].publish(img)

    def wait_n(self, n, timeout=10.0):
        return self.ros.spin_until(lambda: len(self.got) >= n, timeout)


def _msgs(core, stamp_ns):
    x, y = float(core.state.x[0]), float(core.state.y[0])
    st = c.time_from_ns(stamp_ns)
    s = core.state
    mean, std = core.gpr.predict(core.state.x, core.state.y)
    grid = c.grid_to_msg(mean[0].transpose(1, 2, 0), std[0].transpose(1, 2, 0), (x, y), core.cfg.gpr.resolution, st)
    return (c.odom_to_msg(st, x, y, s.yaw[0], s.surge[0], s.yaw_rate[0]),
            c.flow_to_msg(st, *core.flow_measured[0]), grid)


@pytest.mark.ros
def test_policy_node_flies_the_policy_and_zeroes_bad_inputs(ros_session, tmp_path):
    pfile = untrained_policy_file(tmp_path / "untrained.pt")
    controller, cfg, _ = load_controller(str(pfile))
    pilot = Pilot(controller, cfg)
    drv = Driver(ros_session)
    node = spawn_node("khalasi_policy.node", params={"policy": str(pfile), "input_timeout": 0.4, "max_age": 1.0,
                                                     "warn_period": 0.0})
    with node:
        assert drv.matched(), node.log_text()
        core = _core(1)
        drv.pubs[c.GOAL].publish(c.goal_to_msg(0.0, *core.goal[0]))
        dt_ns = 500_000_000
        # 1. a consistent set per stamp -> exactly the pilot's thrust on the decoded inputs
        for k in range(6):
            odom, flow, grid = _msgs(core, k * dt_ns)
            drv.send(k * dt_ns, odom, flow, grid)
            assert drv.wait_n(k + 1), node.log_text()
            assert drv.got[-1][0] == k * dt_ns
            left, right, a = pilot.thrust(_inputs(core, k * dt_ns, wire=True))
            assert drv.got[-1][1] == (left, right)
            assert (left, right) != (0.0, 0.0)
            core.step(a[None])
        k = 6
        # 2. grid never comes -> zero after input_timeout
        odom, flow, _ = _msgs(core, k * dt_ns)
        drv.send(k * dt_ns, odom, flow)
        assert drv.wait_n(7), node.log_text()
        assert drv.got[-1] == (k * dt_ns, (0.0, 0.0))
        # 3. malformed odometry (wrong frame) -> zero
        k = 7
        odom, flow, grid = _msgs(core, k * dt_ns)
        odom.header.frame_id = "odom"
        drv.send(k * dt_ns, odom, flow, grid)
        assert drv.wait_n(8), node.log_text()
        assert drv.got[-1] == (k * dt_ns, (0.0, 0.0))
        # 4. a grid of the wrong size (8 x 8 cells, same extent) -> zero
        k = 8
        odom, flow, _ = _msgs(core, k * dt_ns)
        small = c.grid_to_msg(np.zeros((8, 8, 2)), np.ones((8, 8, 2)) * 0.05, (core.state.x[0], core.state.y[0]),
                              8.0, c.time_from_ns(k * dt_ns))
        drv.send(k * dt_ns, odom, flow, small)
        assert drv.wait_n(9), node.log_text()
        assert drv.got[-1] == (k * dt_ns, (0.0, 0.0))
        # 5. a grid with NaN in it (malformed) -> zero
        k = 9
        odom, flow, (img, info) = _msgs(core, k * dt_ns)
        data = bytearray(img.data)
        data[0:4] = np.float32(np.nan).tobytes()
        img.data = bytes(data)
        drv.send(k * dt_ns, odom, flow, (img, info))
        assert drv.wait_n(10), node.log_text()
        assert drv.got[-1] == (k * dt_ns, (0.0, 0.0))
        # 6. good again -> the policy flies again (nothing stale is kept)
        k = 10
        odom, flow, grid = _msgs(core, k * dt_ns)
        drv.send(k * dt_ns, odom, flow, grid)
        assert drv.wait_n(11), node.log_text()
        left, right, _ = pilot.thrust(_inputs(core, k * dt_ns, wire=True))
        assert drv.got[-1] == (k * dt_ns, (left, right))
        # 7. odometry stops -> one zero command, stamped with the last answered stamp
        assert drv.wait_n(12, timeout=5.0), node.log_text()
        assert drv.got[-1] == (k * dt_ns, (0.0, 0.0))
        # 8. a stamp overtaken by newer odometry is never answered, not even when its grid comes late
        n = len(drv.got)
        odom30, flow30, grid30 = _msgs(core, 30 * dt_ns)
        drv.send(30 * dt_ns, odom30, flow30)                       # its grid is late
        odom33, flow33, grid33 = _msgs(core, 33 * dt_ns)
        drv.send(33 * dt_ns, odom33, flow33, grid33)
        assert drv.wait_n(n + 1), node.log_text()
        drv.send(30 * dt_ns, grid=grid30)
        drv.ros.spin_for(1.0)
        later = drv.got[n:]        # 33's command, then (odometry stopped) at most one zero, stamped 33 too
        assert later[0] == (33 * dt_ns, pilot.thrust(_inputs(core, 33 * dt_ns, wire=True))[:2])
        assert later[1:] in ([], [(33 * dt_ns, (0.0, 0.0))]), later
        # 9. odometry going back in time is a new run (a replay starting over): answered again
        n = len(drv.got)
        core2 = _core(1)
        odom0, flow0, grid0 = _msgs(core2, 0)
        drv.send(0, odom0, flow0, grid0)
        assert drv.wait_n(n + 1), node.log_text()
        assert drv.got[n] == (0, pilot.thrust(_inputs(core2, 0, wire=True))[:2])
        assert node.alive, node.log_text()
        log = node.log_text()
    for warning in ("no reconstruction", "malformed odometry", "malformed reconstruction", "the policy needs 16 x 16",
                    "no odometry for", "went back in time"):
        assert warning in log, (warning, log)


@pytest.mark.ros
def test_policy_node_reports_a_missing_policy_file_and_exits(ros_env, tmp_path):
    node = spawn_node("khalasi_policy.node", params={"policy": str(tmp_path / "nope.pt")})
    with node:
        code = node.wait(60)
    assert code == 1
    assert "no policy file" in node.log_text()
