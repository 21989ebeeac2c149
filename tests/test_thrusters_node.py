"""The thrusters node: lockstep determinism, sanitised commands, timeouts and episode ends.

The test process plays the rest of the graph: it answers every odometry
message with a scripted true flow and a scripted thrust command stamped like
it.  Each run is compared with the pure MissionStepper driven by the same
scripts, so the node must reproduce the core bit for bit.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import spawn_node, wait_for_subscribers
from khalasi_thrusters import VesselParams
from khalasi_thrusters.mission import MissionConfig, MissionStepper

pytestmark = pytest.mark.ros
DT = 0.5
T = VesselParams().max_thrust


def swirl(x, y, t):
    """A smooth, pose- and time-dependent current (any divergence amplifies)."""
    return 0.3 * math.sin(y / 20.0) + 0.1 * math.cos(t / 7.0), 0.2 * math.cos(x / 30.0)


def with_disc(flow, cx, cy, r):
    def f(x, y, t):
        return (math.nan, math.nan) if math.hypot(x - cx, y - cy) < r else flow(x, y, t)
    return f


def script_thrust(k):
    if k == 5:
        return math.nan, 4.0           # NaN: zeroed and counted
    if k == 7:
        return 25.0, -30.0             # out of range: clipped and counted
    return 4.0 + 3.0 * math.sin(0.3 * k), 5.0 + 2.0 * math.cos(0.2 * k)


class Graph:
    """The rest of the graph, in the test process."""

    def __init__(self, session, flow, thrust, skip_flow=(), skip_thrust=(), dt=DT):
        n = session.node
        self.dt = dt
        self.wall = []
        self.session = session
        self.flow, self.thrust = flow, thrust
        self.skip_flow, self.skip_thrust = set(skip_flow), set(skip_thrust)
        self.pub_flow = c.make_publisher(n, c.FLOW_TRUE)
        self.pub_thrust = c.make_publisher(n, c.THRUST_COMMAND)
        self.odom, self.status, self.energy, self.goal, self.clock = [], [], [], [], []
        self.subs = [c.make_subscription(n, c.ODOM, self._on_odom),
                     c.make_subscription(n, c.MISSION_STATUS, lambda m: self.status.append(
                         (c.stamp_ns(m), c.msg_to_status(m)))),
                     c.make_subscription(n, c.ENERGY, lambda m: self.energy.append(
                         (c.stamp_ns(m), c.msg_to_energy(m)))),
                     c.make_subscription(n, c.GOAL, lambda m: self.goal.append(c.msg_to_goal(m))),
                     c.make_subscription(n, c.CLOCK, lambda m: self.clock.append(c.msg_to_clock(m)))]

    def _on_odom(self, msg):
        o = c.msg_to_odom(msg)
        self.odom.append(o)
        self.wall.append(time.monotonic())
        k = round(o.t / self.dt)
        if k not in self.skip_flow:
            self.pub_flow.publish(c.flow_to_msg(msg.header.stamp, *self.flow(o.x, o.y, o.t), allow_nan=True))
        if k not in self.skip_thrust:
            self.pub_thrust.publish(c.thrust_to_msg(msg.header.stamp, *self.thrust(k)))

    def finals(self):
        return [s for _, s in self.status if s.done]

    def run(self, params, episodes=1, timeout=30.0):
        base = {"mode": "lockstep", "command_timeout_s": 5.0, "wait_odom_subscribers": 1,
                "markers_every": 0}
        with spawn_node("khalasi_thrusters.node", {**base, **params}) as proc:
            ok = self.session.spin_until(lambda: len(self.finals()) >= episodes or not proc.alive, timeout)
            assert ok and proc.alive, proc.log_text()
            self.session.spin_for(0.1)
            log = proc.log_text()
        assert proc.returncode == 0, log
        return log


def reference(params, flow, thrust):
    """The same mission through the pure core: (odometry tuples, final stepper)."""
    cfg = MissionConfig(dt=DT, max_steps=params.get("max_steps", 1500),
                        goal_radius=params.get("goal_radius", 5.0),
                        bounds=(params.get("x_min", 0.0), params.get("x_max", 300.0),
                                params.get("y_min", 0.0), params.get("y_max", 100.0)))
    m = MissionStepper(cfg)
    m.reset((params["start_x"], params["start_y"]), (params["goal_x"], params["goal_y"]),
            params.get("start_yaw", 0.0))
    poses = []
    for k in range(cfg.max_steps + 1):
        s = m.state
        poses.append((k * DT, float(s.x[0]), float(s.y[0]), float(s.yaw[0]), float(s.surge[0]),
                      float(s.yaw_rate[0])))
        if m.observe(*flow(s.x[0], s.y[0], k * DT))[0] != 0:
            break
        m.step(*thrust(k))
    return poses, m


def odom_tuples(odom):
    return [(o.t, o.x, o.y, o.yaw, o.surge, o.yaw_rate) for o in odom]


BASE = {"start_x": 40.0, "start_y": 45.0, "start_yaw": 0.2, "goal_x": 290.0, "goal_y": 50.0, "max_steps": 60}


def test_lockstep_is_deterministic_and_equals_the_core(ros_session):
    runs = []
    for _ in range(2):
        g = Graph(ros_session, swirl, script_thrust)
        g.run(BASE)
        runs.append(g)
        for s in g.subs:
            ros_session.node.destroy_subscription(s)
    ref_poses, ref = reference(BASE, swirl, script_thrust)
    a, b = (odom_tuples(g.odom) for g in runs)
    assert a == b, "two lockstep runs differ"
    assert a == ref_poses, "the node differs from MissionStepper"
    assert len(a) == 61
    final = runs[0].finals()[0]
    assert (final.state, final.step, final.episode) == ("timed_out", 60, 0)
    assert final.bad_commands == 2 and final.missed_commands == 0 and final.missing_flow == 0
    assert final.distance_to_goal == float(ref.distance_to_goal[0])
    t_final, energy = runs[0].energy[-1]
    assert t_final == 60 * 500_000_000
    assert energy == c.EnergyReport(float(ref.thrust_impulse[0]), float(ref.electrical[0]),
                                    float(ref.step_thrust_impulse[0]), float(ref.step_electrical[0]))
    assert [t for t, _ in runs[0].status] == [k * 500_000_000 for k in range(61)]
    assert runs[0].goal == [(290.0, 50.0)]
    assert runs[0].clock and runs[0].clock[-1] == 30.0


@pytest.mark.parametrize("case", ["collided", "reached", "left_domain"])
def test_episode_end_statuses(ros_session, case):
    if case == "collided":
        params = {**BASE, "start_x": 40.0, "start_y": 50.0, "start_yaw": 0.0}
        flow, thrust = with_disc(lambda x, y, t: (0.1, 0.0), 60.0, 50.0, 8.0), (lambda k: (5.0, 5.0))
    elif case == "reached":
        params = {**BASE, "start_x": 270.0, "start_y": 50.0, "start_yaw": 0.0}
        flow, thrust = swirl, (lambda k: (T, T))
    else:
        params = {**BASE, "start_x": 292.0, "start_y": 50.0, "start_yaw": 0.0, "goal_x": 10.0}
        flow, thrust = (lambda x, y, t: (0.5, 0.0) if x <= 300 else (math.nan, math.nan)), (lambda k: (T, T))
    g = Graph(ros_session, flow, thrust)
    g.run(params)
    ref_poses, ref = reference(params, flow, thrust)
    final = g.finals()[0]
    assert final.state == case == ref.status_name(0)
    assert 0 < final.step < params["max_steps"] and final.step == int(ref.steps[0])
    assert odom_tuples(g.odom) == ref_poses


def test_timeouts_hold_the_command_and_the_flow_and_reset_continues_time(ros_session):
    params = {**BASE, "max_steps": 8, "command_timeout_s": 0.3, "on_end": "reset", "max_episodes": 2}
    g = Graph(ros_session, swirl, script_thrust, skip_flow={3}, skip_thrust={4})
    log = g.run(params, episodes=2)
    first, second = g.finals()
    assert (first.state, first.step, first.episode) == ("timed_out", 8, 0)
    assert first.missed_commands == 1 and first.missing_flow == 1 and first.bad_commands == 2
    # the second episode starts one step after the first ended: stamps never repeat
    assert (second.episode, second.step) == (1, 8) and second.missed_commands == 0
    stamps = [o.t for o in g.odom]
    assert stamps == sorted(set(stamps)) and stamps[9] == 9 * DT
    assert (g.odom[9].x, g.odom[9].y) == (BASE["start_x"], BASE["start_y"])
    # the held command is the previous step's applied thrust: step 4 repeats step 3's
    m = MissionStepper(MissionConfig(dt=DT, max_steps=8))
    m.reset((BASE["start_x"], BASE["start_y"]), (BASE["goal_x"], BASE["goal_y"]), BASE["start_yaw"])
    last_flow = (0.0, 0.0)
    for k in range(8):
        o = m.state
        f = last_flow if k == 3 else swirl(o.x[0], o.y[0], k * DT)
        last_flow = f
        m.observe(*f)
        m.step(*(tuple(m.last_thrust[0]) if k == 4 else script_thrust(k)))
    assert (g.odom[8].x, g.odom[8].y, g.odom[8].yaw) == (m.state.x[0], m.state.y[0], m.state.yaw[0])
    assert "holding the last command" in log and "using the last known value" in log


def step_energy_and_bad(cmd, dt):
    """The step energy (thrust impulse, electrical) a command costs, and whether it is a bad one."""
    m = MissionStepper(MissionConfig(dt=dt, max_steps=2))
    m.reset((BASE["start_x"], BASE["start_y"]), (BASE["goal_x"], BASE["goal_y"]), BASE["start_yaw"])
    m.observe(0.0, 0.0)
    m.step(*cmd)
    return (float(m.step_thrust_impulse[0]), float(m.step_electrical[0])), int(m.bad_commands[0])


def realtime_thrust(k):
    """script_thrust's bad commands, each sent for three steps in a row: a realtime tick applies the newest
    command, and a test held up by a loaded machine can answer two poses at once, so one is never applied."""
    if 5 <= k < 8:
        return math.nan, 4.0
    if 11 <= k < 14:
        return 25.0, -30.0
    return script_thrust(k)


def test_realtime_mode_paces_steps_by_the_wall_clock(ros_session):
    dt, n = 0.05, 20
    g = Graph(ros_session, swirl, realtime_thrust, dt=dt)
    g.run({**BASE, "mode": "realtime", "control_dt": dt, "max_steps": n, "command_timeout_s": 1.0,
           "wait_energy_subscribers": 1})
    final = g.finals()[0]
    assert (final.state, final.step) == ("timed_out", n)
    assert [round(o.t / dt) for o in g.odom] == list(range(n + 1))
    # Not faster than the wall clock.  The wall times are when the test received each pose, which on a
    # loaded machine can be late (the first one most often): the pace is the median slope over every pair
    # of poses at least n/2 steps apart, so a few late poses move it by little; a node stepping as fast as
    # it is answered (lockstep's pace) makes a few ms per step.
    w = np.array(g.wall)
    pace = float(np.median([(w[j] - w[i]) / (j - i) for i in range(n + 1) for j in range(i + n // 2, n + 1)]))
    assert pace >= 0.9 * dt, (pace, np.diff(w).round(3).tolist())
    # Sanitising works the same in realtime: each step that applies a bad command counts it once.  Which
    # command a tick applies is the newest one received (timing: under load a bad one can be applied more
    # often, or less), so it is read off the step's energy, which tells the scripted commands apart (the NaN
    # one zeroed, the out-of-range one clipped); a held command (missed, the start's zero thrust while the
    # first command is not in) is not counted again.
    cmds = {realtime_thrust(k) for k in range(n)} | {(0.0, 0.0)}
    cost = dict(step_energy_and_bad(cmd, dt) for cmd in cmds)
    assert len(cost) == len(cmds)                            # each command its own step energy
    energy = dict(g.energy)
    status = dict(g.status)
    dt_ns = round(dt * 1e9)
    applied_bad = 0
    for k in range(1, n + 1):
        e, s, before = energy[k * dt_ns], status[k * dt_ns], status[(k - 1) * dt_ns]
        applied = (e.step_thrust_impulse, e.step_electrical)
        assert applied in cost, (k, applied)                 # a scripted command, sanitised as the core does
        counted = s.bad_commands - before.bad_commands
        held = s.missed_commands - before.missed_commands
        assert counted == (cost[applied] if not held else 0), (k, counted, held)
        applied_bad += counted
    assert final.bad_commands == applied_bad >= 1


def test_bad_messages_are_logged_not_fatal(ros_session):
    """Malformed inputs (wrong frame, z != 0, a 1e6 m/s flow) are rejected, counted in mission/status and
    logged each under its own rate limit; the run goes on exactly as without them."""
    n = ros_session.node
    bad_pub = c.make_publisher(n, c.THRUST_COMMAND)
    bad_flow = c.make_publisher(n, c.FLOW_TRUE)

    def thrust(k):
        msg = c.thrust_to_msg(k * DT, 1.0, 1.0)
        msg.vector.z = 3.0
        bad_pub.publish(msg)          # malformed twin of every command
        return 1.0, 1.0

    def flow(x, y, t):
        msg = c.flow_to_msg(t, 0.0, 0.0)
        msg.vector.x = 1e6            # implausible twin of every flow (the real one follows)
        bad_flow.publish(msg)
        return swirl(x, y, t)

    g = Graph(ros_session, flow, thrust)
    log = g.run({**BASE, "max_steps": 5})
    final = g.finals()[0]
    assert final.state == "timed_out" and final.missed_commands == 0 and final.missing_flow == 0
    # each bad twin comes from another publisher than its good message, so the two are not ordered: the
    # twin of the last stamp may be rejected after the episode's final status went out (5 counted, not 6)
    assert final.rejected_commands in (5, 6) and final.rejected_flow in (5, 6) and final.callback_errors == 0
    assert "rejected thrust/command" in log and "rejected flow/true" in log and "plausibility bound" in log
    poses, _ = reference({**BASE, "max_steps": 5}, swirl, lambda k: (1.0, 1.0))
    assert odom_tuples(g.odom) == poses


def test_bad_parameters_exit_with_a_clear_error(ros_env):
    with spawn_node("khalasi_thrusters.node", {"mode": "warp"}) as proc:
        assert proc.wait(20) == 2
    assert "mode must be one of" in proc.log_text()


def test_with_the_real_flow_node_a_dry_pose_ends_as_collided(ros_session):
    """thrusters + flow_sim as two processes, the test as the policy: the disc's NaN
    flow/true ends the episode (no deadlock) exactly where the pure core says."""
    import importlib.util
    from pathlib import Path

    from khalasi_msgs_py.testing import wait_for_publishers

    here = Path(__file__).parent
    spec = importlib.util.spec_from_file_location("flow_fixtures", here / "flow_fixtures.py")
    fixtures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fixtures)
    disc = fixtures.DiscFlow()

    def flow(x, y, t):
        u, v = disc.velocity(np.array([x]), np.array([y]), t)
        return float(u[0]), float(v[0])

    n = ros_session.node
    pub = c.make_publisher(n, c.THRUST_COMMAND)
    odom, finals = [], []
    thrust = lambda k: (3.0, 3.2)  # a slight left turn

    def on_odom(msg):
        odom.append(c.msg_to_odom(msg))
        pub.publish(c.thrust_to_msg(msg.header.stamp, *thrust(round(odom[-1].t / DT))))

    subs = [c.make_subscription(n, c.ODOM, on_odom),
            c.make_subscription(n, c.MISSION_STATUS, lambda m: finals.append(c.msg_to_status(m))
                                if c.msg_to_status(m).done else None)]
    params = {"start_x": 20.0, "start_y": 45.0, "start_yaw": 0.0, "goal_x": 90.0, "goal_y": 50.0,
              "x_max": 100.0, "max_steps": 400, "wait_odom_subscribers": 2, "markers_every": 0}
    env = {"PYTHONPATH": str(here)}
    with spawn_node("khalasi_flow_sim.node", {"flow": "flow_fixtures:DiscFlow", "use_sim_time": True},
                    env=env) as fproc:
        fsub = c.make_subscription(n, c.FLOW_TRUE, lambda m: None)
        assert wait_for_publishers(fsub, 1, 30.0), fproc.log_text()
        with spawn_node("khalasi_thrusters.node", params) as tproc:
            ok = ros_session.spin_until(lambda: finals or not tproc.alive, 30.0)
            assert ok and finals, tproc.log_text() + fproc.log_text()
    ref_poses, ref = reference(params, flow, thrust)
    assert finals[0].state == "collided" == ref.status_name(0)
    assert finals[0].step == int(ref.steps[0]) and finals[0].missing_flow == 0
    assert odom_tuples(odom) == ref_poses
    for s in subs:
        n.destroy_subscription(s)


def test_lockstep_waits_for_its_peers_before_step_zero(ros_session):
    """No odometry goes out until odom has wait_odom_subscribers subscribers."""
    g = Graph(ros_session, swirl, script_thrust)
    params = {**BASE, "mode": "lockstep", "max_steps": 3, "wait_odom_subscribers": 2, "markers_every": 0}
    with spawn_node("khalasi_thrusters.node", params) as proc:
        assert wait_for_subscribers(g.pub_flow, 1, 30.0), proc.log_text()
        ros_session.spin_for(1.5)
        assert g.odom == [], "stepped before its peers were there"
        second = c.make_subscription(ros_session.node, c.ODOM, lambda m: None)   # the second peer
        assert ros_session.spin_until(lambda: len(g.finals()) == 1, 20.0), proc.log_text()
    assert [o.t for o in g.odom] == [0.0, 0.5, 1.0, 1.5]
    ros_session.node.destroy_subscription(second)


def test_step_zero_waits_for_the_energy_subscriber(ros_session):
    """energy is not latched and each publisher matches a subscriber on its own: with
    wait_energy_subscribers no odometry goes out until energy has its subscriber (the mission's
    recorder), which then gets every report, step 0's included (a fleet mission's recorder once lost it)."""
    g = Graph(ros_session, swirl, script_thrust)
    ros_session.node.destroy_subscription(g.subs[2])                 # no energy subscriber yet
    params = {**BASE, "max_steps": 3, "wait_energy_subscribers": 1}
    with spawn_node("khalasi_thrusters.node", {"mode": "lockstep", "wait_odom_subscribers": 1,
                                               "markers_every": 0, **params}) as proc:
        assert wait_for_subscribers(g.pub_flow, 1, 30.0), proc.log_text()
        ros_session.spin_for(1.0)
        assert g.odom == [], "stepped before energy had its subscriber"
        late = []
        sub = c.make_subscription(ros_session.node, c.ENERGY, lambda m: late.append(c.stamp_ns(m)))
        assert ros_session.spin_until(lambda: len(g.finals()) == 1 and len(late) == 4, 20.0), (late, proc.log_text())
    assert late == [k * 500_000_000 for k in range(4)]
    for s in [sub, *g.subs[:2], *g.subs[3:]]:
        ros_session.node.destroy_subscription(s)


def test_step_zero_waits_for_the_writers_links_in_their_diagnostics(ros_session):
    """wait_links: the thrusters node cannot see whether another node's writer has matched its readers
    (a reliable, volatile writer drops a sample for a reader it has not matched), so it waits for the
    named node's diagnostics links status: nothing steps while the policy reports 1 of 2 matched
    thrust/command subscriptions, the episode starts once it reports 2."""
    g = Graph(ros_session, swirl, script_thrust)
    diag = c.make_publisher(ros_session.node, c.DIAGNOSTICS)
    diag.publish(c.faults_to_msg(0.0, "policy", {}, links={c.THRUST_COMMAND: 1}))
    params = {**BASE, "max_steps": 3, "wait_links": "policy:thrust/command>=2"}
    with spawn_node("khalasi_thrusters.node", {"mode": "lockstep", "wait_odom_subscribers": 1,
                                               "markers_every": 0, **params}) as proc:
        assert wait_for_subscribers(diag, 1, 30.0) and wait_for_subscribers(g.pub_flow, 1, 30.0), proc.log_text()
        ros_session.spin_for(1.0)
        assert g.odom == [], "stepped before the policy's writer had matched both readers"
        diag.publish(c.faults_to_msg(0.0, "policy", {}, links={c.THRUST_COMMAND: 2}))
        assert ros_session.spin_until(lambda: len(g.finals()) == 1, 20.0), proc.log_text()
    assert [o.t for o in g.odom] == [0.0, 0.5, 1.0, 1.5]
    for sub in g.subs:
        ros_session.node.destroy_subscription(sub)
    ros_session.node.destroy_publisher(diag)


def test_latched_links_of_many_writers_all_reach_a_late_thrusters_node(ros_session):
    """Five writers' diagnostics are latched before the thrusters node starts: on matching, their
    historical samples arrive at once, and a depth-1 reader queue of a keyless topic keeps only the
    newest (a loaded CI machine's thrusters never saw the GPR's); its deeper queue hears all five."""
    g = Graph(ros_session, swirl, script_thrust)
    names = [f"writer{i}" for i in range(5)]
    pubs = [c.make_publisher(ros_session.node, c.DIAGNOSTICS) for _ in names]
    for pub, name in zip(pubs, names):
        pub.publish(c.faults_to_msg(0.0, name, {}, links={c.THRUST_COMMAND: 1}))
    waits = ", ".join(f"{n}:thrust/command>=1" for n in names)
    params = {**BASE, "max_steps": 2, "wait_links": waits, "startup_timeout_s": 60.0}
    with spawn_node("khalasi_thrusters.node", {"mode": "lockstep", "wait_odom_subscribers": 1,
                                               "markers_every": 0, **params}) as proc:
        assert ros_session.spin_until(lambda: len(g.finals()) == 1, 30.0), proc.log_text()
    assert "starting without" not in proc.log_text()
    for sub in g.subs:
        ros_session.node.destroy_subscription(sub)
    for pub in pubs:
        ros_session.node.destroy_publisher(pub)


def test_a_bad_wait_links_value_is_one_line_and_exit_2():
    with spawn_node("khalasi_thrusters.node", {**BASE, "wait_links": "policy thrust/command 2"}) as proc:
        assert proc.wait(30) == 2, proc.log_text()
    assert "wait_links entry 'policy thrust/command 2' is not 'node:topic>=count'" in proc.log_text()
    assert "Traceback" not in proc.log_text()


def test_a_late_status_subscriber_still_gets_the_final_status(ros_session):
    """mission/status is latched: a subscriber that matches only after a short lockstep episode has
    ended (the mission runner's race, seen once in CI) still receives the episode's final status."""
    g = Graph(ros_session, swirl, script_thrust)
    for s in g.subs[1:]:                       # keep odom only: no status subscriber during the episode
        ros_session.node.destroy_subscription(s)
    params = {**BASE, "mode": "lockstep", "max_steps": 5, "wait_odom_subscribers": 1, "markers_every": 0,
              "command_timeout_s": 5.0}
    with spawn_node("khalasi_thrusters.node", params) as proc:
        assert ros_session.spin_until(lambda: len(g.odom) == 6, 30.0), proc.log_text()
        ros_session.spin_for(0.5)
        late = []
        sub = c.make_subscription(ros_session.node, c.MISSION_STATUS, lambda m: late.append(c.msg_to_status(m)))
        assert ros_session.spin_until(lambda: any(s.done for s in late), 20.0), (late, proc.log_text())
    assert late[-1].state == "timed_out" and late[-1].step == 5
    ros_session.node.destroy_subscription(sub)
    ros_session.node.destroy_subscription(g.subs[0])
