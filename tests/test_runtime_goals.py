"""Goals at run time, separate missions that never hear each other, and fleets.

* The thrusters node alone (the test plays the rest of the graph): a ``goal_pose`` sent the way RViz
  sends it starts the next episode from where the boat is, one sent mid-episode replaces the goal,
  a malformed one is refused and the node goes on; the poses equal the pure core's.
* Two goals in a row to one graph (``mission --episodes 2``): no node restarts, episode 1 starts
  where episode 0 ended, the GPR window carries over.
* Two missions started at once on one domain, and a ``--boats 2`` fleet, each give exactly the solo
  result: go-to-goal reads only the state, so the graph equals the env bit for bit (tested in
  test_bringup_mission.py), and the env is the solo reference here.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from khalasi_bringup import mission
from khalasi_bringup.analysis import boat_namespaces, load_series
from khalasi_bringup.analysis import run as analyze_run
from khalasi_bringup.bag import read_messages
from khalasi_flow_sim import make_flow
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import isolated_ros_env, spawn_node, wait_for_subscribers
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.pilot import load_controller
from khalasi_thrusters.mission import MissionConfig, MissionStepper

pytestmark = pytest.mark.ros
FLOW, STEPS = "double_gyre", 60
DT = 0.5
START, GOAL0, GOAL1, GOAL2 = (40.0, 45.0), (290.0, 50.0), (60.0, 80.0), (20.0, 20.0)


def flow_at(x, y, t):
    return 0.2 * math.sin(y / 20.0), 0.1 * math.cos(x / 30.0)


def thrust_at(k):
    return 4.0 + math.sin(0.3 * k), 5.0


def rviz_goal(x, y, frame=c.MAP_FRAME):
    """What RViz's 2D Goal Pose publishes: a heading in the orientation."""
    msg = c.goal_to_msg(c.time_from_ns(0), x, y)
    msg.header.frame_id = frame
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(0.4), math.cos(0.4)
    return msg


def test_goal_pose_starts_the_next_episode_from_where_the_boat_is(ros_session):
    n = ros_session.node
    pub_flow, pub_thrust = c.make_publisher(n, c.FLOW_TRUE), c.make_publisher(n, c.THRUST_COMMAND)
    pub_goal = c.make_publisher(n, c.GOAL_POSE)
    odom, finals, goals = [], [], []

    def on_odom(msg):
        o = c.msg_to_odom(msg)
        odom.append(o)
        pub_flow.publish(c.flow_to_msg(msg.header.stamp, *flow_at(o.x, o.y, o.t)))
        pub_thrust.publish(c.thrust_to_msg(msg.header.stamp, *thrust_at(round(o.t / DT))))

    def on_status(msg):
        st = c.msg_to_status(msg)
        if st.done:
            finals.append(st)

    subs = [c.make_subscription(n, c.ODOM, on_odom), c.make_subscription(n, c.MISSION_STATUS, on_status),
            c.make_subscription(n, c.GOAL, lambda m: goals.append(c.msg_to_goal(m)))]
    params = {"mode": "lockstep", "wait_odom_subscribers": 1, "markers_every": 0, "max_steps": 8,
              "start_x": START[0], "start_y": START[1], "start_yaw": 0.2, "goal_x": GOAL0[0], "goal_y": GOAL0[1]}
    with spawn_node("khalasi_thrusters.node", params) as proc:
        assert ros_session.spin_until(lambda: len(finals) == 1, 30.0), proc.log_text()
        assert wait_for_subscribers(pub_goal, 1, 10.0, ros_session.spin_once)
        pub_goal.publish(rviz_goal(*GOAL1, frame="odom"))     # wrong frame: refused, nothing starts
        ros_session.spin_for(0.5)
        assert len(finals) == 1 and len(odom) == 9 and proc.alive
        pub_goal.publish(rviz_goal(*GOAL1))
        assert ros_session.spin_until(lambda: len(odom) >= 12, 30.0), proc.log_text()
        pub_goal.publish(rviz_goal(*GOAL2))                    # mid-episode: replaces the goal
        assert ros_session.spin_until(lambda: len(finals) == 2, 30.0), proc.log_text()
        ros_session.spin_for(0.2)
        log = proc.log_text()
    for s in subs:
        n.destroy_subscription(s)
    assert proc.returncode == 0, log
    assert "rejected goal_pose" in log
    first, second = finals
    assert (first.episode, first.step, second.episode, second.step) == (0, 8, 1, 8)
    assert [o.t for o in odom] == [k * DT for k in range(18)]          # stamps go on, never repeat
    # episode 1 starts at episode 0's last pose and speed; the goal replaced mid-way is the one reported
    assert (odom[9].x, odom[9].y, odom[9].yaw, odom[9].surge) == (odom[8].x, odom[8].y, odom[8].yaw, odom[8].surge)
    assert goals[-1] == GOAL2 and GOAL1 in goals
    # the same through the pure core: reset, 8 steps, continue_to, 8 steps (the goal change does not move
    # the boat, the scripted thrust does)
    m = MissionStepper(MissionConfig(dt=DT, max_steps=8))
    m.reset(START, GOAL0, 0.2)
    core = []
    for ep in range(2):
        for k in range(9):
            s = m.state
            core.append((float(s.x[0]), float(s.y[0]), float(s.yaw[0]), float(s.surge[0])))
            m.observe(*flow_at(s.x[0], s.y[0], (9 * ep + k) * DT))
            if k < 8:
                m.step(*thrust_at(9 * ep + k))
        m.continue_to(GOAL1)
    assert [(o.x, o.y, o.yaw, o.surge) for o in odom] == core
    assert second.distance_to_goal == pytest.approx(math.hypot(odom[-1].x - GOAL2[0], odom[-1].y - GOAL2[1]))


def _env_episode(seed, max_steps=STEPS):
    controller, cfg, _ = load_controller("go_to_goal")
    cfg = replace(cfg, max_steps=max_steps)
    (env,) = evaluate_controller(controller, make_flow(FLOW), cfg.layout, 1, seed, cfg, trajectories=True)
    return env


def _warnings(logs: Path | None) -> str:
    """The nodes' warnings (a missed command, a dropped grid): what a divergence from the env needs to be read."""
    if logs is None:
        return ""
    return "\n".join(f"{p.name}: {line}" for p in sorted(logs.glob("*.log"))
                     for line in p.read_text(errors="replace").splitlines() if "WARN" in line or "ERROR" in line)


def _same_as_env(res, env, od, logs: Path | None = None):
    traj = np.array(env["trajectory"])
    assert (res.state, res.steps) == (env["status"], env["steps"]), _warnings(logs)
    diverged = np.flatnonzero(np.any(od[:, 1:3] != traj[:len(od), :2], axis=1)) if len(od) == len(traj) else []
    assert np.array_equal(od[:, 1:3], traj[:, :2]), (f"first pose off the env's: {diverged[:1]}", _warnings(logs))
    assert (res.thrust_impulse, res.electrical) == (env["thrust_impulse"], env["electrical"])


@pytest.mark.slow
def test_two_goals_in_a_row_to_one_graph(tmp_path):
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        r0, r1 = mission.run_mission(FLOW, 5, None, 2, tmp_path / "run", "go_to_goal", progress=False,
                                     overrides={"thrusters": {"max_steps": STEPS},
                                                "policy": {"vrx_thrusters": True}}, echo=lambda *a: None)
    logs = tmp_path / "run" / "logs"
    assert sorted(p.name for p in logs.glob("*.log")) == ["flow_sim.log", "gpr.log", "policy.log", "recorder.log",
                                                          "thrusters.log"]     # one process per node
    assert "episode 1 from here" in (logs / "thrusters.log").read_text()
    assert r0.bag == r1.bag and r0.complete and r1.complete, (r0.recorded, r0.expected)
    series = load_series(r0.bag)
    od = series.odom
    n0 = r0.steps + 1
    _same_as_env(r0, _env_episode(5), od[:n0], logs)                     # the first is the env's own
    # the second flies the env's seed-6 goal from where the first ended, stamps going on
    assert (od[n0, 1], od[n0, 2], od[n0, 3]) == (od[n0 - 1, 1], od[n0 - 1, 2], od[n0 - 1, 3])
    assert od[n0, 0] == od[n0 - 1, 0] + DT * 1e9
    assert tuple(r1.setup["goal"]) == tuple(mission.episode_setup(make_flow(FLOW), load_controller("go_to_goal")[1],
                                                          6, 1).goal)
    assert r1.steps > 0 and math.isfinite(r1.thrust_impulse)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert [r["index"] for r in summary["results"]] == [0, 1]
    # the GPR window carried over: episode 1's first grid is sure of the flow where episode 0 passed,
    # 8+ m behind the boat (an emptied window would hold the one sample at the boat: std near the prior)
    t1 = int(od[n0, 0])
    img = info = None
    for m in read_messages(r0.bag, ["/" + c.FLOW_RECONSTRUCTION, "/" + c.FLOW_RECONSTRUCTION_INFO]):
        if m.topic == "/" + c.FLOW_RECONSTRUCTION and c.stamp_ns(m.msg) == t1:
            img = m.msg
        elif m.topic == "/" + c.FLOW_RECONSTRUCTION_INFO and c.ns_from_time(m.msg.map_load_time) == t1:
            info = m.msg
    grid = c.msg_to_grid(img, info)
    dist = np.hypot(od[:n0, 1] - od[n0, 1], od[:n0, 2] - od[n0, 2])
    far = int(np.argmax(np.where(dist < 28.0, dist, -1.0)))          # inside the 64 m grid
    assert dist[far] > 8.0
    col = int((od[far, 1] - grid.origin[0]) // grid.resolution)
    row = int((od[far, 2] - grid.origin[1]) // grid.resolution)
    prior = load_controller("go_to_goal")[1].gpr.signal_std[0]
    assert grid.std[row, col, 0] < 0.5 * prior, (grid.std[row, col, 0], prior)
    # viewers and other simulators: a speed image per grid; each thruster's command on its own Float64 topic
    # (VRX), the same values in the same order as thrust/command's
    counts = json.loads((tmp_path / "run" / "summary.json").read_text())["analysis"]["message_counts"]
    poses = r0.steps + 1 + r1.steps + 1
    assert counts["/" + c.FLOW_SPEED_IMAGE] == poses
    vrx = {side: [m.msg.data for m in read_messages(r0.bag, ["/" + topic])]
           for side, topic in (("left", c.THRUSTER_LEFT), ("right", c.THRUSTER_RIGHT))}
    cmds = [(m.msg.vector.x, m.msg.vector.y) for m in read_messages(r0.bag, ["/" + c.THRUST_COMMAND])]
    assert list(zip(vrx["left"], vrx["right"])) == cmds and len(cmds) == poses


def _cli(out, seed, *extra, env=None):
    return subprocess.Popen([sys.executable, "-m", "khalasi_bringup", "mission", "--flow", FLOW, "--seed", str(seed),
                             "--policy", "go_to_goal", "--set", f"thrusters.max_steps={STEPS}", "--out", str(out),
                             "--no-progress", *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


@pytest.mark.slow
def test_two_missions_at_once_on_one_domain_give_their_solo_results(tmp_path):
    # the old default put both on domain 0, where one runner took the other's final status as its own
    env = dict(os.environ, ROS_DOMAIN_ID="0", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(tmp_path / "roslog"))
    procs = {seed: _cli(tmp_path / f"seed{seed}", seed, env=env) for seed in (1, 2)}
    outs = {seed: p.communicate(timeout=400)[0] for seed, p in procs.items()}
    domains = set()
    for seed, p in procs.items():
        assert p.returncode == 0, outs[seed][-3000:]
        assert "all complete" in outs[seed]
        domains |= {line.split()[2] for line in outs[seed].splitlines() if line.startswith("ROS domain ")}
        res = mission.EpisodeResult(**json.loads((tmp_path / f"seed{seed}" / "summary.json").read_text())["result"])
        assert res.recorded == res.expected                               # exactly, nothing of the other
        _same_as_env(res, _env_episode(seed), load_series(res.bag).odom)
    assert len(domains) == 2


@pytest.mark.slow
def test_a_fleet_of_two_flies_exactly_the_two_solo_episodes(tmp_path):
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        b1, b2 = mission.run_mission(FLOW, 1, None, 1, tmp_path / "run", "go_to_goal", progress=False,
                                     overrides={"thrusters": {"max_steps": STEPS}}, echo=lambda *a: None,
                                     boats=2)
    assert (b1.boat, b2.boat) == ("boat1", "boat2") and b1.bag == b2.bag      # one bag for the fleet
    assert boat_namespaces(b1.bag) == ["boat1", "boat2"]
    for res, seed in ((b1, 1), (b2, 2)):
        assert res.complete and res.recorded == res.expected, (res.recorded, res.expected)
        _same_as_env(res, _env_episode(seed), load_series(res.bag, namespace=res.boat).odom)
    # one /clock, boat 1's: one tick per pose of boat 1
    assert b1.recorded["/clock"] == b1.steps + 1 and "/clock" not in b2.recorded
    result = analyze_run(b1.bag, tmp_path / "analysis", draw_flow=False, quiet=True)
    assert sorted(result["boats"]) == ["boat1", "boat2"]
    assert [result["boats"][b]["episodes"][0]["steps"] for b in ("boat1", "boat2")] == [b1.steps, b2.steps]
    assert Path(result["png"]).stat().st_size > 20_000


def test_a_real_boat_graph_gpr_and_policy_flies_a_goal_from_rviz(ros_session):
    """The real boat's launch: GPR + policy under /boat1 with wall time, the test as the drivers (odometry,
    flow sensor, motor driver), a goal from RViz's tool on goal_pose; no simulator, no mission runner."""
    n = ros_session.node
    ns = "boat1"
    cfg = load_controller("go_to_goal")[1]
    g = cfg.gpr
    gpr_params = {"grid_size": int(g.grid_size), "extent": float(g.extent), "t_limit": int(g.t_limit),
                  "measurement_wait": 0.25}
    # input_timeout is generous: a stamp whose grid comes late is answered with zero thrust by design, and on a
    # loaded CI machine the GPR's first fits took over 1 s (two zero commands before the turn); this test is
    # about flying the RViz goal, the timeout has its own tests
    pol_params = {"policy": "go_to_goal", "measurement_wait": 0.25, "input_timeout": 10.0, "vrx_thrusters": True}

    def topic(name):
        return f"/{ns}/{name}"

    def pub(name):
        spec = c.topic_spec(name)
        return n.create_publisher(spec.msg_type, topic(name), spec.qos_profile)

    cmds, vrx_left, vrx_right = {}, [], []

    def sub(name, cb):
        spec = c.topic_spec(name)
        return n.create_subscription(spec.msg_type, topic(name), cb, spec.qos_profile)

    subs = [sub(c.THRUST_COMMAND, lambda m: cmds.setdefault(c.stamp_ns(m), c.msg_to_thrust(m))),
            sub(c.THRUSTER_LEFT, lambda m: vrx_left.append(m.data)),
            sub(c.THRUSTER_RIGHT, lambda m: vrx_right.append(m.data))]
    p_odom, p_flow, p_goal = pub(c.ODOM), pub(c.FLOW_MEASURED), pub(c.GOAL_POSE)
    t0 = 1_797_000_000 * 10**9                                       # wall-clock stamps, as on a boat
    x, y, yaw = 50.0, 50.0, 0.0

    def send(k):
        st = c.time_from_ns(t0 + k * 10**8)
        p_odom.publish(c.odom_to_msg(st, x + 0.05 * k, y, yaw, 0.3, 0.0))
        p_flow.publish(c.flow_to_msg(st, 0.1, 0.0))

    with spawn_node("khalasi_gpr.node", gpr_params, namespace="/" + ns) as gpr, \
            spawn_node("khalasi_policy.node", pol_params, namespace="/" + ns) as pol:
        for p in (p_odom, p_flow, p_goal):
            assert wait_for_subscribers(p, 1, 30.0, ros_session.spin_once), pol.log_text() + gpr.log_text()
        assert ros_session.spin_until(lambda: all(s.get_publisher_count() >= 1 for s in subs), 30.0)
        send(0)                                                       # no goal yet: answered with zero thrust
        assert ros_session.spin_until(lambda: t0 in cmds, 15.0), pol.log_text()
        assert cmds[t0] == (0.0, 0.0)
        p_goal.publish(rviz_goal(x + 100.0, y + 60.0))                # ahead and to the left (north-east)
        # goal_pose is volatile and arrives when it arrives (a loaded CI machine took over 0.3 s): fly once the
        # policy has logged it, which it does in the callback that sets it
        assert ros_session.spin_until(lambda: "goal_pose (150.00, 110.00) m" in pol.log_text(), 15.0), pol.log_text()
        for k in range(1, 6):
            send(k)
            assert ros_session.spin_until(lambda k=k: t0 + k * 10**8 in cmds, 15.0), pol.log_text()
        ros_session.spin_for(0.3)
        log = pol.log_text()
    for s in subs:
        n.destroy_subscription(s)
    assert "goal_pose (150.00, 110.00) m" in log
    flown = [cmds[t0 + k * 10**8] for k in range(1, 6)]
    assert all(right > 0 and right > left for left, right in flown), flown   # turning left, to the goal
    assert list(zip(vrx_left, vrx_right)) == [cmds[t] for t in sorted(cmds)]   # the VRX topics carry the same N
