"""The GPR node: the pairing/robustness rules (pure ReconstructionStream) and the node
itself across processes (odometry + measurements in, grids out, compared with a
FlowReconstructor computed here)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped

from khalasi_gpr import FlowReconstructor, GPRConfig
from khalasi_gpr.stream import COUNT_KEYS, ReconstructionStream
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_publishers, wait_for_subscribers

S = c.NS_PER_S // 2          # one control step (0.5 s) in ns
CFG = GPRConfig(t_limit=6, grid_size=8, extent=32.0)


def flow_at(x, y):
    return 0.1 * math.sin(x / 7.0) + 0.05, 0.08 * math.cos(y / 5.0)


def pose(k):
    return 3.0 + 0.4 * k, -2.0 + 0.3 * math.sin(k / 2.0)


def stream(**kw):
    return ReconstructionStream(FlowReconstructor(CFG), **kw)


def expected(samples, centre):
    rec = FlowReconstructor(CFG)
    for k in samples:
        x, y = pose(k)
        rec.add(x, y, k * 0.5, *flow_at(x, y))
    return rec.predict(*centre)


def assert_update(g, k, samples):
    assert g.stamp_ns == k * S
    assert (g.cx, g.cy) == pose(k)
    mean, std = expected(samples, pose(k))
    np.testing.assert_allclose(g.mean, mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.std, std, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- pure stream rules

def test_odometry_then_measurement_gives_the_env_sequence():
    s = stream()
    for k in range(10):
        assert s.on_odometry(k * S, *pose(k), now=k) == []
        (g,) = s.on_measurement(k * S, *flow_at(*pose(k)), now=k)
        assert_update(g, k, range(max(0, k - CFG.t_limit + 1), k + 1))
        assert g.added and g.window == min(k + 1, CFG.t_limit)
    assert s.counts["grids"] == s.counts["samples"] == 10 and s.pending == (0, 0)


def test_measurement_before_its_odometry_is_paired():
    s = stream()
    assert s.on_measurement(0, *flow_at(*pose(0)), now=0.0) == []
    (g,) = s.on_odometry(0, *pose(0), now=0.0)
    assert_update(g, 0, [0])


def test_missing_measurement_publishes_the_unchanged_window_after_the_wait():
    s = stream(measurement_wait=0.25)
    s.on_odometry(0, *pose(0), now=0.0)
    assert s.poll(now=0.2) == []
    (g,) = s.poll(now=0.26)                           # empty window: the prior-only grid
    assert not g.added and g.window == 0
    assert np.all(g.mean == 0) and np.all(g.std == np.asarray(CFG.signal_std)[:, None, None])
    s.on_odometry(S, *pose(1), now=1.0)
    s.on_measurement(S, *flow_at(*pose(1)), now=1.0)
    # a newer odometry resolves an older one still waiting
    s.on_odometry(2 * S, *pose(2), now=2.0)
    (g,) = s.on_odometry(3 * S, *pose(3), now=2.01)
    assert_update(g, 2, [1])
    assert s.counts["no_measurement"] == 2
    # the late measurement of step 2 is dropped as out of order
    assert s.on_measurement(2 * S, 0.1, 0.1, now=2.1) == []
    assert s.counts["out_of_order"] == 1


@pytest.mark.parametrize("bad", [(math.nan, 0.1), (0.1, math.inf), (-math.inf, math.nan)])
def test_non_finite_measurement_is_dropped_and_its_grid_goes_out_at_once(bad):
    s = stream()
    s.on_odometry(0, *pose(0), now=0.0)
    s.on_measurement(0, *flow_at(*pose(0)), now=0.0)
    s.on_odometry(S, *pose(1), now=1.0)
    (g,) = s.on_measurement(S, *bad, now=1.0)
    assert_update(g, 1, [0])
    assert s.counts["non_finite"] == 1 and len(s.rec) == 1


def test_repeated_and_out_of_order_measurements_are_dropped():
    s = stream()
    for k in range(3):
        s.on_odometry(k * S, *pose(k), now=k)
        s.on_measurement(k * S, *flow_at(*pose(k)), now=k)
    assert s.on_measurement(2 * S, 0.3, 0.3, now=3) == []      # repeated
    assert s.on_measurement(1 * S, 0.3, 0.3, now=3) == []      # old
    assert s.counts["out_of_order"] == 2 and len(s.rec) == 3


def test_measurement_whose_odometry_never_comes_is_dropped():
    s = stream(pairing_timeout=1.0)
    s.on_measurement(5 * S, 0.1, 0.1, now=0.0)
    assert s.poll(now=1.1) == [] and s.counts["no_odometry"] == 1
    s.on_measurement(7 * S, 0.1, 0.1, now=2.0)
    s.on_odometry(8 * S, *pose(8), now=2.0)                     # odometry skipped step 7
    assert s.counts["no_odometry"] == 2 and s.pending == (1, 0)


def test_time_going_backwards_empties_the_window():
    s = stream()
    for k in range(5):
        s.on_odometry(k * S, *pose(k), now=k)
        s.on_measurement(k * S, *flow_at(*pose(k)), now=k)
    assert len(s.rec) == 5
    s.on_odometry(0, *pose(0), now=10.0)                         # replay restarts
    assert len(s.rec) == 0 and s.counts["time_resets"] == 1
    (g,) = s.on_measurement(0, *flow_at(*pose(0)), now=10.0)
    assert_update(g, 0, [0])
    assert s.on_odometry(0, *pose(0), now=10.1) == [] and s.counts["duplicate_odometry"] == 1


def test_episode_end_empties_the_window_before_the_next_update():
    s = stream()
    for k in range(3):
        s.on_odometry(k * S, *pose(k), now=k)
        if k == 2:
            s.mark_episode_end(2 * S)       # the final status may overtake step 2's measurement
        s.on_measurement(k * S, *flow_at(*pose(k)), now=k)
    assert len(s.rec) == 3
    s.on_odometry(3 * S, *pose(3), now=3)
    (g,) = s.on_measurement(3 * S, *flow_at(*pose(3)), now=3)
    assert_update(g, 3, [3])
    assert s.counts["episode_resets"] == 1


def test_counts_have_every_documented_key():
    assert set(stream().counts) == set(COUNT_KEYS)


# --------------------------------------------------------------------------- across processes

NODE_PARAMS = {"t_limit": CFG.t_limit, "grid_size": CFG.grid_size, "extent": CFG.extent,
               "length_scale": list(CFG.length_scale), "signal_std": list(CFG.signal_std),
               "noise_std": list(CFG.noise_std), "measurement_wait": 0.3, "report_period": 0.5,
               "reset_on_episode_end": True}   # the window carries over by default; the reset is tested here


def test_node_publishes_the_reconstruction_of_each_odometry_stamp(ros_session):
    ros = ros_session
    node = ros.node
    grids: dict[int, c.FlowGrid] = {}
    pairer = c.GridPairer()

    def keep(grid):
        if grid is not None:
            grids[grid.stamp_ns] = grid

    sub_img = c.make_subscription(node, c.FLOW_RECONSTRUCTION, lambda m: keep(pairer.add_image(m)))
    sub_info = c.make_subscription(node, c.FLOW_RECONSTRUCTION_INFO, lambda m: keep(pairer.add_info(m)))
    pub_odom = c.make_publisher(node, c.ODOM)
    pub_flow = c.make_publisher(node, c.FLOW_MEASURED)
    pub_status = c.make_publisher(node, c.MISSION_STATUS)

    with spawn_node("khalasi_gpr.node", NODE_PARAMS) as proc:
        assert wait_for_publishers(sub_img, 1, 20, ros.spin_once), proc.log_text()
        assert wait_for_publishers(sub_info, 1, 20, ros.spin_once), proc.log_text()
        for pub in (pub_odom, pub_flow, pub_status):
            assert wait_for_subscribers(pub, 1, 20, ros.spin_once), proc.log_text()

        def step(k, measure=True, value=None, stamp=None):
            stamp = k * S if stamp is None else stamp
            x, y = pose(k)
            pub_odom.publish(c.odom_to_msg(c.time_from_ns(stamp), x, y, 0.1 * k))
            if measure:
                if value is None:
                    pub_flow.publish(c.flow_to_msg(c.time_from_ns(stamp), *flow_at(x, y)))
                else:                                     # raw message: the contract would refuse NaN
                    m = Vector3Stamped()
                    m.header.stamp = c.time_from_ns(stamp)
                    m.header.frame_id = c.MAP_FRAME
                    m.vector.x, m.vector.y = value
                    pub_flow.publish(m)
            assert ros.spin_until(lambda: stamp in grids, 10), (k, proc.log_text())
            return grids.pop(stamp)

        def check(grid, k, samples):
            mean, std = expected(samples, pose(k))
            assert grid.shape == (CFG.grid_size, CFG.grid_size)
            np.testing.assert_allclose(grid.mean, mean.transpose(1, 2, 0), rtol=0, atol=1e-5)
            np.testing.assert_allclose(grid.std, std.transpose(1, 2, 0), rtol=0, atol=1e-5)
            np.testing.assert_allclose(grid.centre, pose(k), rtol=0, atol=1e-9)
            assert grid.resolution == CFG.resolution
            xs, ys = grid.cell_centres()
            ref_x, ref_y = FlowReconstructor(CFG).grid_coordinates(*pose(k))
            np.testing.assert_allclose(xs, ref_x, atol=1e-9)
            np.testing.assert_allclose(ys, ref_y, atol=1e-9)

        # step 0 without a measurement: the prior-only grid after measurement_wait
        g = step(0, measure=False)
        check(g, 0, [])
        assert np.all(g.mean == 0) and np.allclose(g.std, np.asarray(CFG.signal_std, np.float32))
        # steps 1..9: the window fills and slides past t_limit = 6
        for k in range(1, 10):
            check(step(k), k, range(max(1, k - CFG.t_limit + 1), k + 1))
        window = list(range(4, 10))
        # a NaN measurement is dropped: the grid of step 10 is the unchanged window's
        check(step(10, value=(math.nan, 0.1)), 10, window)
        # a final status at step 10: step 11 starts from an empty window
        pub_status.publish(c.status_to_msg(c.time_from_ns(10 * S), c.MissionStatus("reached", 10, 0)))
        ros.spin_for(0.5)                        # status and odometry are different topics
        check(step(11), 11, [11])
        # a late measurement for step 5 is dropped (no grid), then time jumps back: window emptied
        pub_flow.publish(c.flow_to_msg(c.time_from_ns(5 * S), 0.5, 0.5))
        assert ros.spin_until(lambda: "out_of_order=1" in proc.log_text(), 5), proc.log_text()
        assert not grids
        g = step(12, stamp=0)                    # replay restarting at t = 0 (pose of step 12)
        rec = FlowReconstructor(CFG)
        x, y = pose(12)
        rec.add(x, y, 0.0, *flow_at(x, y))
        mean, _ = rec.predict(x, y)
        np.testing.assert_allclose(g.mean, mean.transpose(1, 2, 0), rtol=0, atol=1e-5)
        assert ros.spin_until(lambda: "time=1 episode=1" in proc.log_text(), 5), proc.log_text()
        log = proc.log_text()
        assert proc.alive, log
        last = [line for line in log.splitlines() if "grids=" in line][-1]
        assert "grids=13 samples=11 no_measurement=2" in last and "non_finite=1" in last, last
        assert "out_of_order=1" in last and "no_odometry=0" in last, last
        assert proc.stop() == 0


def test_node_refuses_an_invalid_configuration(ros_env):
    with spawn_node("khalasi_gpr.node", {"length_scale": [9.0, 9.0, 9.0]}) as proc:
        code = proc.wait(timeout=30)
        log = proc.log_text()
    assert code != 0 and "length_scale must be [value] or [vx, vy]" in log, log


def test_node_reports_its_writers_matched_subscriptions_in_its_diagnostics(ros_session):
    """The links status (khalasi/gpr/links) is the writer's own count, which no reader can see: it rises
    when a subscriber of flow/reconstruction appears, within the link poll, without any fault counted."""
    ros = ros_session
    links: list[dict] = []
    sub_diag = c.make_subscription(ros.node, c.DIAGNOSTICS,
                                   lambda m: links.append(c.msg_to_links(m).get("gpr")))
    with spawn_node("khalasi_gpr.node", NODE_PARAMS) as proc:
        assert ros.spin_until(lambda: any(links), 20), proc.log_text()
        assert links[-1] == {c.FLOW_RECONSTRUCTION: 0, c.FLOW_RECONSTRUCTION_INFO: 0}
        sub_img = c.make_subscription(ros.node, c.FLOW_RECONSTRUCTION, lambda m: None)
        assert ros.spin_until(lambda: links[-1] and links[-1][c.FLOW_RECONSTRUCTION] == 1, 20), (links,
                                                                                              proc.log_text())
        assert links[-1][c.FLOW_RECONSTRUCTION_INFO] == 0
    ros.node.destroy_subscription(sub_img)
    ros.node.destroy_subscription(sub_diag)
