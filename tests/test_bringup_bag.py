"""Recorder -> bag -> two independent readers; a killed recorder's chunks; analysis of a bag."""
from __future__ import annotations

import json
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from khalasi_bringup import analysis
from khalasi_bringup.bag import (BagWriter, bag_info, is_finalised, iter_stream, read_messages, read_messages_mcap,
                                 reindex)
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_subscribers

N = 60


def _grid(k: int):
    rng = np.random.default_rng(k)
    mean = rng.normal(0.0, 0.2, (16, 16, 2))
    std = np.abs(rng.normal(0.0, 0.05, (16, 16, 2)))
    return c.grid_to_msg(mean, std, (10.0 + k, 40.0), 4.0, c.step_time(k, 0.5)), mean, std


def _wait_status(path: Path, pred, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            st = json.loads(path.read_text())
            if pred(st):
                return st
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    return None


@pytest.mark.ros
def test_recorded_bag_reads_back_identically_with_rosbags_and_mcap(ros_session, tmp_path):
    ros = ros_session
    names = (c.ODOM, c.FLOW_MEASURED, c.FLOW_RECONSTRUCTION, c.FLOW_RECONSTRUCTION_INFO, c.GOAL, c.THRUST_COMMAND,
             c.MISSION_STATUS)
    pubs = {n: c.make_publisher(ros.node, n) for n in names}
    pubs[c.GOAL].publish(c.goal_to_msg(0.0, 290.0, 50.0))      # latched: must be caught though sent first
    out, status = tmp_path / "bag", tmp_path / "status.json"
    rec = spawn_node("khalasi_bringup", extra_args=["record", "--out", str(out), "--status-file", str(status),
                                                    "--meta", "flow=double_gyre", "--meta", "seed=3"])
    with rec:
        assert all(wait_for_subscribers(p, 1, timeout=30) for p in pubs.values()), rec.log_text()
        assert _wait_status(status, lambda s: all(s["publishers"][f"/{n}"] >= 1 for n in names)), rec.log_text()
        sent = {}
        for k in range(N):
            st = c.step_time(k, 0.5)
            (img, info), _, _ = _grid(k)
            msgs = {c.ODOM: c.odom_to_msg(st, 10.0 + k, 40.0, 0.01 * k, 0.5, -0.1),
                    c.FLOW_MEASURED: c.flow_to_msg(st, 0.1 * math.sin(k), -0.2),
                    c.FLOW_RECONSTRUCTION_INFO: info, c.FLOW_RECONSTRUCTION: img,
                    c.THRUST_COMMAND: c.thrust_to_msg(st, k / N * 10.0, -1.0),
                    c.MISSION_STATUS: c.status_to_msg(st, c.MissionStatus("running", k, 0, 100.0 - k))}
            for n, m in msgs.items():
                pubs[n].publish(m)
                sent.setdefault(n, []).append(m)
            ros.spin_once(0.0)
        assert _wait_status(status, lambda s: s["message_count"] >= N * 6 + 1), rec.log_text()
        rec.proc.send_signal(signal.SIGINT)
        assert rec.wait(20) == 0, rec.log_text()
    assert is_finalised(out)
    info = bag_info(out)
    assert info.custom_data == {"flow": "double_gyre", "seed": "3"}
    for n in names:
        assert info.topics[f"/{n}"]["count"] == (1 if n == c.GOAL else N), n
    assert info.topics["/goal"]["offered_qos"][0]["durability"] == "transient_local"
    assert info.topics["/odom"]["offered_qos"][0]["reliability"] == "reliable"
    # every contract topic is listed, the silent ones with 0 messages, as rosbag2 does
    assert {t.name if t.name.startswith("/") else "/" + t.name for t in c.TOPICS} == set(info.topics)
    assert info.topics["/energy"]["count"] == 0

    for reader in (read_messages, read_messages_mcap):
        got = {}
        for m in reader(out):
            got.setdefault(m.topic.lstrip("/"), []).append(m.msg)
        assert c.msg_to_goal(got[c.GOAL][0]) == (290.0, 50.0)
        for k in range(N):
            o = c.msg_to_odom(got[c.ODOM][k])
            assert (o.stamp_ns, o.x, o.y, o.yaw, o.surge, o.yaw_rate) == (
                k * 500_000_000, 10.0 + k, 40.0, 0.01 * k, 0.5, -0.1), reader.__name__
            assert c.msg_to_flow(got[c.FLOW_MEASURED][k]) == (0.1 * math.sin(k), -0.2)
            assert c.msg_to_thrust(got[c.THRUST_COMMAND][k]) == (k / N * 10.0, -1.0)
            assert c.msg_to_status(got[c.MISSION_STATUS][k]).distance_to_goal == 100.0 - k
            img, info_m = got[c.FLOW_RECONSTRUCTION][k], got[c.FLOW_RECONSTRUCTION_INFO][k]
            if not isinstance(img.data, (bytes, bytearray)):       # rosbags gives numpy arrays
                img.data = bytes(np.asarray(img.data, dtype=np.uint8))
            g = c.msg_to_grid(img, info_m)
            _, mean, std = _grid(k)
            np.testing.assert_array_equal(g.mean, mean.astype(np.float32))
            np.testing.assert_array_equal(g.std, std.astype(np.float32))
            assert g.origin == (10.0 + k - 32.0, 40.0 - 32.0)


@pytest.mark.ros
def test_killed_recorder_leaves_chunks_that_reindex_recovers(ros_session, tmp_path):
    ros = ros_session
    pub = c.make_publisher(ros.node, c.ODOM)
    out, status = tmp_path / "bag", tmp_path / "status.json"
    rec = spawn_node("khalasi_bringup", extra_args=["record", c.ODOM, "--out", str(out), "--status-file",
                                                    str(status), "--chunk-bytes", "4096",
                                                    "--flush-interval", "0.2"])
    with rec:
        assert wait_for_subscribers(pub, 1, timeout=30), rec.log_text()
        for k in range(300):   # in bursts of 30 (the publisher keeps the last 50 unacknowledged)
            pub.publish(c.odom_to_msg(c.step_time(k, 0.5), float(k), 1.0, 0.0))
            if k % 30 == 29:
                assert _wait_status(status, lambda s, k=k: s["message_count"] >= k + 1), rec.log_text()
        st = _wait_status(status, lambda s: s["message_count"] >= 300 and s["chunks_flushed"] >= 2)
        assert st, rec.log_text()
        time.sleep(0.5)   # > flush interval: the tail chunk is flushed too (what is on disk is what we test)
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(10)
    assert not is_finalised(out)
    with pytest.raises(Exception, match="reindex"):
        next(read_messages(out))
    contents = iter_stream(next(out.glob("*.mcap")))
    assert not contents.complete
    # every message of a flushed chunk survives the SIGKILL
    assert len(contents.messages) >= 300 - 40, len(contents.messages)
    counts = reindex(out)
    assert counts == {"/odom": len(contents.messages)}
    assert is_finalised(out) and (out / f"{out.name}.mcap.truncated").exists()
    xs = [c.msg_to_odom(m.msg).x for m in read_messages_mcap(out)]
    assert xs == [float(k) for k in range(len(xs))]
    assert bag_info(out).topics["/odom"]["count"] == len(xs)


@pytest.mark.ros
def test_sigterm_finalises_the_bag_too(ros_session, tmp_path):
    pub = c.make_publisher(ros_session.node, c.FLOW_TRUE)
    out, status = tmp_path / "bag", tmp_path / "status.json"
    rec = spawn_node("khalasi_bringup", extra_args=["record", c.FLOW_TRUE, "--out", str(out), "--status-file",
                                                    str(status)])
    with rec:
        assert wait_for_subscribers(pub, 1, timeout=30), rec.log_text()
        for k in range(10):
            pub.publish(c.flow_to_msg(c.step_time(k, 0.5), math.nan, math.nan, allow_nan=True))
        assert _wait_status(status, lambda s: s["message_count"] >= 10), rec.log_text()
        rec.proc.send_signal(signal.SIGTERM)
        assert rec.wait(20) == 0, rec.log_text()
    assert is_finalised(out) and bag_info(out).topics["/flow/true"]["count"] == 10
    assert all(math.isnan(c.msg_to_flow(m.msg, allow_nan=True)[0]) for m in read_messages(out))


def _mission_bag(path: Path, flow, steps_cap: int = 400):
    """Write a bag as the graph would (contract messages, serialized), driven by MissionStepper."""
    from khalasi_thrusters.mission import MissionConfig, MissionStepper

    cfg = MissionConfig(bounds=tuple(flow.bounds), max_steps=steps_cap)
    ms = MissionStepper(cfg, 1)
    start, goal = (30.0, 75.0), (100.0, 40.0)
    ms.reset(start, goal, 0.0)
    t_log = 1_000_000_000
    with BagWriter(path, custom_data={"flow": "double_gyre", "time_offset": "12.5", "seed": "0"}) as w:
        from geometry_msgs.msg import PoseStamped, Vector3Stamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        from diagnostic_msgs.msg import DiagnosticArray
        for topic, typ in (("/odom", Odometry), ("/energy", JointState), ("/mission/status", DiagnosticArray),
                           ("/thrust/command", Vector3Stamped), ("/goal", PoseStamped)):
            w.add_topic(topic, f"{typ.__module__.split('.')[0]}/msg/{typ.__name__}")

        def put(topic, msg):
            nonlocal t_log
            t_log += 1000
            w.write(topic, t_log, serialize_message(msg))

        put("/goal", c.goal_to_msg(0.0, *goal))
        k, thrusts = 0, []
        while True:
            st = c.step_time(k, 0.5)
            s = ms.state
            put("/odom", c.odom_to_msg(st, s.x[0], s.y[0], s.yaw[0], s.surge[0], s.yaw_rate[0]))
            u, v = flow.velocity(s.x, s.y, 12.5 + k * 0.5)
            status = int(ms.observe(u, v)[0])
            put("/energy", c.energy_to_msg(st, c.EnergyReport(float(ms.thrust_impulse[0]), float(ms.electrical[0]),
                                                              float(ms.step_thrust_impulse[0]),
                                                              float(ms.step_electrical[0]))))
            put("/mission/status", c.status_to_msg(st, c.MissionStatus(ms.status_name(0), int(ms.steps[0]), 0,
                                                                       float(ms.distance_to_goal[0]))))
            bearing = math.atan2(goal[1] - s.y[0], goal[0] - s.x[0])
            err = (bearing - s.yaw[0] + math.pi) % (2 * math.pi) - math.pi
            left, right = 4.0 - 3.0 * err, 4.0 + 3.0 * err
            put("/thrust/command", c.thrust_to_msg(st, left, right))   # the final pose is answered too
            if status != 0:
                break
            thrusts.append((left, right))
            ms.step(left, right)
            k += 1
    return ms, thrusts


def test_analysis_reports_what_the_mission_did(tmp_path):
    from khalasi_flow_sim import make_flow

    flow = make_flow("double_gyre")
    ms, thrusts = _mission_bag(tmp_path / "bag", flow)
    s = ms.summary(0)
    for reader in ("rosbags", "mcap"):
        res = analysis.run(tmp_path / "bag", tmp_path / reader, reader=reader, quiet=True)
        (ep,) = res["episodes"]
        assert ep["state"] == s["status"] and ep["reached"] == (s["status"] == "reached")
        assert ep["steps"] == s["steps"] == len(thrusts)
        assert ep["thrust_impulse"] == s["thrust_impulse"] and ep["electrical"] == s["electrical"]
        assert ep["commands"] == len(thrusts)
        assert ep["thrust_left_mean_abs"] == pytest.approx(np.mean([abs(t[0]) for t in thrusts]))
        assert ep["final"] == [s["x"], s["y"]]
        assert ep["start"] == [30.0, 75.0] and ep["goal"] == [100.0, 40.0]
        assert ep["path_length"] > math.hypot(s["x"] - 30.0, s["y"] - 75.0) - 1e-9
        assert (tmp_path / reader / "analysis.png").stat().st_size > 20_000
        assert json.loads((tmp_path / reader / "analysis.json").read_text())["episodes"][0]["steps"] == s["steps"]
    assert s["status"] in ("reached", "timed_out", "left_domain", "collided")   # a finished episode


@pytest.mark.ros
def test_replay_keeps_timing_clock_and_latching(ros_session, tmp_path):
    from khalasi_bringup.bag import qos

    bag = tmp_path / "bag"
    n, gap_ns = 20, 100_000_000
    with BagWriter(bag) as w:
        w.add_topic("/goal", "geometry_msgs/msg/PoseStamped", [qos(transient_local=True, depth=1)])
        w.add_topic("/odom", "nav_msgs/msg/Odometry", [qos(depth=50)])
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [qos(depth=1)])
        w.write("/goal", 10**9 - 1, serialize_message(c.goal_to_msg(0.0, 5.0, 6.0)))
        for k in range(n):
            w.write("/clock", 10**9 + k * gap_ns, serialize_message(c.clock_to_msg(c.step_time(k, 0.5))))
            w.write("/odom", 10**9 + k * gap_ns + 1, serialize_message(c.odom_to_msg(c.step_time(k, 0.5), k, 0, 0)))
    ros = ros_session
    got = {"odom": [], "clock": [], "goal": []}
    c.make_subscription(ros.node, c.ODOM, lambda m: got["odom"].append((time.monotonic(), c.msg_to_odom(m))))
    c.make_subscription(ros.node, c.CLOCK, lambda m: got["clock"].append(c.msg_to_clock(m)))
    rp = spawn_node("khalasi_bringup", extra_args=["replay", str(bag), "--rate", "2", "--wait-for", c.ODOM])
    with rp:
        assert ros.spin_until(lambda: len(got["odom"]) == n, 60), rp.log_text()
        # a late joiner still gets the goal: the replayed publisher is latched as recorded
        c.make_subscription(ros.node, c.GOAL, lambda m: got["goal"].append(c.msg_to_goal(m)))
        assert ros.spin_until(lambda: got["goal"], 20), rp.log_text()
        ros.spin_for(0.3)
    assert [o.x for _, o in got["odom"]] == list(range(n))
    assert [o.stamp_ns for _, o in got["odom"]] == [k * 500_000_000 for k in range(n)]
    span = got["odom"][-1][0] - got["odom"][0][0]
    assert 0.6 < span < 2.0, span                      # 19 gaps of 0.1 s at rate 2 = 0.95 s
    assert got["goal"] == [(5.0, 6.0)]
    clk = got["clock"]
    assert clk == sorted(clk) and clk[-1] == (n - 1) * 0.5
    assert set(clk) <= {k * 0.5 for k in range(n)}    # recorded sim time, held between samples
    assert len(clk) > n                                # the steady timer re-publishes across the gaps
