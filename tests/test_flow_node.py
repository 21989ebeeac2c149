"""The flow sensor (pure) and the flow simulation node."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry

from khalasi_flow_sim import make_flow
from khalasi_flow_sim.sensor import FlowSensor
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_publishers, wait_for_subscribers

HERE = Path(__file__).parent
FIXTURE_ENV = {"PYTHONPATH": str(HERE)}


# --------------------------------------------------------------------------- pure sensor

def test_sensor_noise_is_a_function_of_seed_and_stamp_only():
    s = FlowSensor(noise_std=0.1, seed=5)
    a = [s.measure(0.2, -0.1, k * 500_000_000) for k in range(50)]
    b = [s.measure(0.2, -0.1, k * 500_000_000) for k in reversed(range(50))][::-1]
    assert a == b                                            # order does not matter
    assert a != [FlowSensor(noise_std=0.1, seed=6).measure(0.2, -0.1, k * 500_000_000) for k in range(50)]
    assert FlowSensor(seed=5).measure(0.2, -0.1, 0) == (0.2, -0.1)   # no noise: exact


def test_sensor_noise_and_dropout_statistics():
    s = FlowSensor(noise_std=0.05, dropout=0.3, seed=2)
    out = [s.measure(0.4, 0.1, k) for k in range(20000)]
    kept = np.array([m for m in out if m is not None])
    assert abs(1 - len(kept) / len(out) - 0.3) < 0.015
    assert np.allclose(kept.mean(axis=0), (0.4, 0.1), atol=0.002)
    assert np.allclose(kept.std(axis=0), 0.05, rtol=0.03)
    assert all(m is None for m in (FlowSensor(dropout=1.0).measure(0.1, 0.1, k) for k in range(100)))


@pytest.mark.parametrize("bad", [dict(noise_std=-0.1), dict(dropout=1.5), dict(seed=-1), dict(noise_std=math.nan)])
def test_sensor_rejects_bad_settings(bad):
    with pytest.raises(ValueError):
        FlowSensor(**bad)


# --------------------------------------------------------------------------- node

class Probe:
    """Publishes odometry and collects the node's answers by stamp."""

    def __init__(self, session):
        n = session.node
        self.session = session
        self.pub = c.make_publisher(n, c.ODOM)
        self.true, self.measured, self.markers = {}, {}, []
        self.sub_true = c.make_subscription(n, c.FLOW_TRUE, lambda m: self.true.setdefault(
            c.stamp_ns(m), c.msg_to_flow(m, allow_nan=True)))
        # (NaN, NaN) = "no sample for this stamp" is kept as None
        self.sub_meas = c.make_subscription(n, c.FLOW_MEASURED, lambda m: self.measured.setdefault(
            c.stamp_ns(m), None if math.isnan(m.vector.x) else c.msg_to_flow(m)))
        self.sub_markers = c.make_subscription(n, c.MARKERS, self.markers.append)

    def connect(self, proc, timeout=30.0):
        for ok in (wait_for_subscribers(self.pub, 1, timeout), wait_for_publishers(self.sub_true, 1, timeout),
                   wait_for_publishers(self.sub_meas, 1, timeout)):
            assert ok, proc.log_text()

    def send(self, k, x, y, yaw=0.0):
        self.pub.publish(c.odom_to_msg(c.step_time(k, 0.5), x, y, yaw))
        return k * 500_000_000

    def handshake(self, proc, x, y, tries=20):
        """Send one pose at a time (steps 1000, 1001, ...) until the node answers one: its stamp.  The first
        sample can be lost while the node's subscription is still matching our publisher."""
        for k in range(1000, 1000 + tries):
            stamp = self.send(k, x, y)
            if self.session.spin_until(lambda s=stamp: s in self.true, 0.5):
                return stamp
        raise AssertionError(f"no answer to {tries} poses\n{proc.log_text()}")

    def wait_true(self, stamps, proc, timeout=10.0):
        ok = self.session.spin_until(lambda: all(s in self.true for s in stamps), timeout)
        assert ok, proc.log_text()




@pytest.mark.ros
def test_node_publishes_true_and_seeded_measured_flow_at_the_pose(ros_session):
    params = {"flow": "double_gyre", "noise_std": 0.05, "seed": 3, "time_offset": 12.5}
    flow = make_flow("double_gyre")
    sensor = FlowSensor(0.05, 0.0, 3)
    probe = Probe(ros_session)
    rng = np.random.default_rng(0)
    poses = [(float(rng.uniform(0, 300)), float(rng.uniform(0, 150))) for _ in range(10)]
    with spawn_node("khalasi_flow_sim.node", params) as proc:
        probe.connect(proc)
        stamps = [probe.send(k, x, y) for k, (x, y) in enumerate(poses)]
        probe.wait_true(stamps, proc)
        assert ros_session.spin_until(lambda: len(probe.measured) == len(stamps), 5.0), proc.log_text()
    for (x, y), ts in zip(poses, stamps):
        u, v = flow.velocity(np.array([x]), np.array([y]), ts / 1e9 + 12.5)
        assert probe.true[ts] == (float(u[0]), float(v[0]))
        assert probe.measured[ts] == sensor.measure(float(u[0]), float(v[0]), ts)
        assert probe.measured[ts] != probe.true[ts]


@pytest.mark.ros
def test_node_handles_dry_outside_and_malformed_poses(ros_session):
    params = {"flow": "flow_fixtures:make_disc", "noise_std": 0.01, "dropout": 0.5, "seed": 1}
    flow = make_flow_fixture()
    sensor = FlowSensor(0.01, 0.5, 1)
    probe = Probe(ros_session)
    with spawn_node("khalasi_flow_sim.node", params, env=FIXTURE_ENV) as proc:
        probe.connect(proc)
        bad_frame = c.odom_to_msg(0.0, 20.0, 20.0, 0.0)
        bad_frame.header.frame_id = "odom"
        nan_pose = Odometry()
        nan_pose.header.frame_id, nan_pose.child_frame_id = c.MAP_FRAME, c.BASE_FRAME
        nan_pose.header.stamp = c.time_from_seconds(0.5)
        nan_pose.pose.pose.position.x = math.nan
        nan_pose.pose.pose.orientation.w = 1.0
        probe.pub.publish(bad_frame)
        probe.pub.publish(nan_pose)
        dry = probe.send(2, 50.0, 52.0)             # inside the disc
        outside = probe.send(3, 150.0, 50.0)        # east of the domain
        wet = [probe.send(k, 10.0 + 3.0 * k, 20.0 + k) for k in range(4, 24)]
        probe.wait_true([dry, outside, *wet], proc)
        assert ros_session.spin_until(lambda: all(t in probe.measured for t in (dry, outside, *wet)), 5.0)
        assert proc.alive
        log = proc.log_text()
    assert 0 not in probe.true and 500_000_000 not in probe.true     # malformed: no answer
    assert "rejected odom" in log and "no water" in log
    for ts in (dry, outside):    # no water: NaN flow/true and an explicit "no sample"
        assert all(math.isnan(x) for x in probe.true[ts]) and probe.measured[ts] is None
    kept = 0
    for k, ts in zip(range(4, 24), wet):
        u, v = (float(a[0]) for a in flow.velocity(np.array([10.0 + 3.0 * k]), np.array([20.0 + k]), ts / 1e9))
        assert probe.true[ts] == (u, v)
        expected = sensor.measure(u, v, ts)
        assert probe.measured[ts] == expected      # a dropout is published as "no sample", never left out
        kept += expected is not None
    assert 0 < kept < 20                        # the dropout really removed some


def make_flow_fixture():
    import importlib.util
    spec = importlib.util.spec_from_file_location("flow_fixtures", HERE / "flow_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.make_disc()


@pytest.mark.ros
def test_node_survives_a_failing_user_flow(ros_session):
    probe = Probe(ros_session)
    with spawn_node("khalasi_flow_sim.node", {"flow": "flow_fixtures:FragileFlow"}, env=FIXTURE_ENV) as proc:
        probe.connect(proc)
        fine = probe.handshake(proc, 20.0, 20.0)
        broken = probe.send(2000, 95.0, 20.0)
        assert ros_session.spin_until(lambda: broken in probe.measured, 5.0), proc.log_text()
        after = probe.send(2001, 20.0, 20.0)                          # and it goes on answering
        probe.wait_true([fine, after], proc)
        assert proc.alive and broken not in probe.true and probe.measured[broken] is None
        assert ros_session.spin_until(lambda: "flow evaluation failed" in proc.log_text(), 5.0), proc.log_text()


@pytest.mark.ros
def test_node_publishes_field_markers(ros_session):
    probe = Probe(ros_session)
    params = {"flow": "double_gyre", "field_markers_period_s": 0.2, "field_markers_spacing": 50.0}
    with spawn_node("khalasi_flow_sim.node", params) as proc:
        assert wait_for_publishers(probe.sub_markers, 1, 30.0), proc.log_text()
        assert ros_session.spin_until(lambda: len(probe.markers) >= 1, 10.0), proc.log_text()
    m = probe.markers[0].markers[0]
    assert m.ns == c.MARKER_NS_FLOW and m.header.frame_id == c.MAP_FRAME
    assert len(m.points) == 6 * 3 * 6            # 6 x 3 arrows over 300 m x 150 m, 3 segments each


@pytest.mark.ros
def test_unknown_flow_exits_with_a_clear_error(ros_env):
    with spawn_node("khalasi_flow_sim.node", {"flow": "no_such_flow"}) as proc:
        assert proc.wait(30) == 2
    assert "unknown flow" in proc.log_text()
