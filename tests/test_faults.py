"""Reliability under faults (issue 19): the fault campaign as tests.

* every node, every hostile field (NaN, inf, 1e308, stamps before 0 / repeated / out of order / ahead,
  wrong frame, wrong encoding or size, implausible values): alive, the documented safe output, a counter
  that went up and is published (``khalasi_bringup.faults``, in-process, a few seconds);
* strict mode: an unexpected exception in a callback stops a node with a named failure (exit 3) instead
  of a logged line and a stall; without it the node logs, counts and carries on;
* every CLI refuses bad input in one line naming the argument and what it allows, exit code 2, nothing
  started, no folder left.
"""
from __future__ import annotations

import math
import os
import sys
import textwrap
from pathlib import Path

import pytest

from khalasi_bringup import faults
from khalasi_bringup.bag import is_finalised
from khalasi_msgs_py.testing import spawn_script

HERE = Path(__file__).parent
S = 1_000_000_000


@pytest.fixture(scope="module")
def campaign():
    return faults.run_campaign()


def test_every_node_survives_every_hostile_input_counts_it_and_answers_safely(campaign):
    bad = [r for r in campaign if not r.ok]
    assert not bad, faults.table(campaign)
    by_node = {n: [r for r in campaign if r.node == n] for n in faults.BUILDERS}
    for node, rows in by_node.items():
        values = " ".join(r.value for r in rows)
        for kind in ("NaN", "inf", "1e308", "sec = -1"):
            assert kind in values, (node, kind)
        assert any(r.field == "frame" for r in rows), node
        assert any(r.field == "stamp" and r.value != "sec = -1" for r in rows), node   # repeated / late / ahead
    # the plausibility bounds are part of the campaign
    assert any("beyond 15" in r.value for r in by_node["thrusters"])
    assert any("jump" in r.value for r in by_node["gpr"])
    assert any(r.topic == "flow/reconstruction" and r.field in ("encoding", "size") for r in by_node["policy"])


def test_the_campaign_fails_a_node_that_raises(monkeypatch):
    """A bug behind a hostile input (here: the sensor raising) is a failing row, not a silent pass."""
    from khalasi_flow_sim.sensor import FlowSensor

    def broken(self, u, v, stamp_ns):
        raise RuntimeError("sensor bug")

    monkeypatch.setattr(FlowSensor, "measure", broken)
    rows = faults.run_campaign(["flow_sim"])
    assert not all(r.ok for r in rows)
    assert any("CallbackFailure" in r.detail and "sensor bug" in r.detail for r in rows)


def test_a_no_sample_before_its_pose_sends_the_grid_with_the_pose_not_after_the_wait():
    """The GPR hears "no sample" for a stamp before that stamp's pose (either order arrives): it remembers
    it, so the lockstep graph never waits measurement_wait for a dropout; a late valid sample still wins."""
    from khalasi_gpr import FlowReconstructor, GPRConfig
    from khalasi_gpr.stream import ReconstructionStream

    s = ReconstructionStream(FlowReconstructor(GPRConfig(grid_size=4, extent=16.0)), measurement_wait=60.0)
    assert s.on_no_sample(0, now=0.0) == []
    (g,) = s.on_odometry(0, 1.0, 2.0, now=0.0)            # at once, no poll needed
    assert not g.added and s.counts["no_sample"] == 1
    assert s.on_no_sample(S, now=0.5) == []
    assert s.on_measurement(S, 0.1, 0.2, now=0.5) == []    # the sensor corrects itself: the sample wins
    (g,) = s.on_odometry(S, 1.5, 2.0, now=0.5)
    assert g.added and len(s.rec) == 1


def test_the_contract_refuses_implausible_values_and_stamps_before_zero():
    from builtin_interfaces.msg import Time

    from khalasi_msgs_py import contract as c

    fast = c.flow_to_msg(0.0, 0.0, 0.0)
    fast.vector.x = 16.0
    with pytest.raises(c.ContractError, match="plausibility bound 15"):
        c.msg_to_flow(fast)
    assert c.msg_to_flow(c.flow_to_msg(0.0, 14.0, 0.0)) == (14.0, 0.0)
    with pytest.raises(c.ContractError, match="sec must be >= 0"):
        c.ns_from_time(Time(sec=-1, nanosec=0))
    odom = c.odom_to_msg(0.0, 1.0, 2.0, 0.0)
    odom.pose.pose.position.x = 2e7
    with pytest.raises(c.ContractError, match="plausibility bound"):
        c.msg_to_odom(odom)
    # no sample: (NaN, NaN) on flow/measured, only both together
    assert all(math.isnan(v) for v in c.msg_to_flow(c.flow_to_msg(0.0, math.nan, math.nan, allow_nan=True),
                                                     allow_nan=True))


def test_fault_counters_round_trip_and_an_older_status_still_decodes():
    from khalasi_msgs_py import contract as c

    msg = c.faults_to_msg(1.5, "gpr", {"pose_jumps": 2, "non_finite": 0})
    assert c.msg_to_faults(msg) == {"gpr": {"non_finite": 0, "pose_jumps": 2}}
    assert msg.status[0].level == msg.status[0].WARN and msg.status[0].message == "2 faults"
    st = c.status_to_msg(0.5, c.MissionStatus("running", 3, 0, 10.0, rejected_flow=4, ignored_stamps=1))
    assert c.msg_to_status(st).rejected_flow == 4 and c.msg_to_status(st).ignored_stamps == 1
    st.status[0].values = [kv for kv in st.status[0].values if kv.key not in c.STATUS_FAULT_KEYS]
    assert c.msg_to_status(st).rejected_flow == 0           # a bag from before the fault counters


def test_links_ride_beside_the_fault_counters_and_parse_back():
    """A node's matched-subscription counts are a second status, khalasi/<node>/links (level OK: a
    count is not a fault), which msg_to_faults leaves out and msg_to_links reads."""
    from khalasi_msgs_py import contract as c

    msg = c.faults_to_msg(1.5, "gpr", {"pose_jumps": 0}, links={c.FLOW_RECONSTRUCTION: 2})
    assert [st.name for st in msg.status] == ["khalasi/gpr", "khalasi/gpr/links"]
    assert msg.status[0].level == msg.status[0].OK and msg.status[1].level == msg.status[1].OK
    assert c.msg_to_faults(msg) == {"gpr": {"pose_jumps": 0}}
    assert c.msg_to_links(msg) == {"gpr": {"flow/reconstruction": 2}}
    assert c.msg_to_links(c.faults_to_msg(1.5, "gpr", {})) == {}
    with pytest.raises(c.ContractError, match="matched counts"):
        c.faults_to_msg(1.5, "gpr", {}, links={"flow/measured": -1})
    assert c.parse_link_waits(" policy:thrust/command>=2, gpr:flow/reconstruction/info>=0,") == {
        ("policy", "thrust/command"): 2, ("gpr", "flow/reconstruction/info"): 0}
    assert c.parse_link_waits("") == {}
    for bad in ("policy:thrust/command", "thrust/command>=2", "policy:thrust/command>=two",
                "policy:thrust/command>=-1", ":x>=1"):
        with pytest.raises(ValueError, match="node:topic>=count"):
            c.parse_link_waits(bad)


def test_mission_writer_links_name_topics_of_the_contract_and_its_per_pose_table():
    from khalasi_bringup import mission
    from khalasi_msgs_py import contract as c

    waits = c.parse_link_waits(mission.writer_link_waits())
    for (node, topic), n in waits.items():
        assert c.topic_spec(topic).name == topic and mission.PER_POSE_TOPICS["/" + topic] == node
        assert n >= 2                                   # a node of the graph and the recorder
    assert {t for (_, t) in waits} == {t[1:] for t, who in mission.PER_POSE_TOPICS.items() if who != "thrusters"}
    assert all(node != "flow_sim" for node, _ in c.parse_link_waits(mission.writer_link_waits(own_flow_sim=False)))


STRICT_NODE = textwrap.dedent("""
    import sys
    from collections import Counter
    from rclpy.node import Node
    from khalasi_msgs_py.node_utils import guarded, run_node, strict_default

    class Buggy(Node):
        def __init__(self):
            super().__init__("buggy")
            self.strict = strict_default()
            self.faults = Counter()
            self.n = 0
            self.create_timer(0.05, self.tick)

        @guarded("tick timer")
        def tick(self):
            self.n += 1
            if self.n == 3:
                raise KeyError("a bug")
            if self.n == 10:
                self.get_logger().info(f"still running, callback_errors={self.faults['callback_errors']}")

    sys.exit(run_node(Buggy, "buggy"))
""")


@pytest.mark.parametrize("strict", ["1", "0"])
def test_strict_mode_turns_a_callback_exception_into_a_named_failure(ros_env, strict):
    proc = spawn_script(STRICT_NODE, env={"KHALASI_STRICT": strict})
    try:
        if strict == "1":
            assert proc.wait(30) == 3, proc.log_text()
            log = proc.log_text()
            assert "callback failure: buggy: unexpected KeyError in tick timer: 'a bug'" in log
            assert "Traceback" in log                      # a bug, so where it happened is shown
        else:
            import time
            deadline = time.monotonic() + 30
            while "still running" not in proc.log_text() and time.monotonic() < deadline:
                time.sleep(0.1)
            log = proc.log_text()
            assert proc.alive and "still running, callback_errors=1" in log, log
            assert "tick timer failed" in log
    finally:
        proc.stop()


# A SIGTERM whose handler shuts the context down while the executor builds its wait set surfaces as
# an RCLError, not ExternalShutdownException (an rclpy race that failed CI once).  Forced here: the
# spin shuts the context down, then raises what rclpy raises in that window.
RACE = textwrap.dedent("""
    import sys
    import rclpy, rclpy.executors
    from rclpy.node import Node
    from khalasi_msgs_py.node_utils import RCLError, run_node

    SHUT = sys.argv[1] == "shutdown"

    def racing_spin(*a, **k):
        if SHUT:
            rclpy.shutdown()
        raise RCLError("failed to initialize wait set: the given context is not valid")

    if sys.argv[2] == "node":
        rclpy.spin = racing_spin
        sys.exit(run_node(lambda: Node("racer"), "racer"))
    else:
        rclpy.executors.SingleThreadedExecutor.spin = racing_spin
        from khalasi_bringup import recorder
        sys.exit(recorder.main(["record", "/flow/true", "--out", sys.argv[3]]))
""")


@pytest.mark.parametrize("who", ["node", "recorder"])
def test_a_signal_racing_the_wait_set_is_a_clean_stop_and_a_real_rcl_error_is_not(ros_env, tmp_path, who):
    proc = spawn_script(RACE, ["shutdown", who, str(tmp_path / "bag")])
    assert proc.wait(30) == 0, proc.log_text()
    assert "RCLError" not in proc.log_text()
    if who == "recorder":
        assert "wrote 0 messages" in proc.log_text() and is_finalised(tmp_path / "bag")
    proc = spawn_script(RACE, ["error", who, str(tmp_path / "bag2")])     # the context still up: a real error
    assert proc.wait(30) != 0
    assert "RCLError" in proc.log_text()


# --------------------------------------------------------------------------- command lines

def _one_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("args, names", [
    (["--flow", "no_such_flow"], ["argument --flow", "no_such_flow", "single_cylinder"]),
    (["--seed", "-1"], ["argument --seed", "0..2147483646"]),
    (["--seed", "abc"], ["argument --seed"]),
    (["--set", "thrusters.max_steps=abc"], ["argument --set", "thrusters.max_steps", "an integer in 1..10000000"]),
    (["--set", "thrusters.max_steps=0"], ["argument --set", "1..10000000"]),
    (["--set", "flow_sim.dropout=1.5"], ["argument --set", "flow_sim.dropout", "0..1"]),
    (["--set", "flow_sim.noise_std=.nan"], ["argument --set", "a finite number"]),
    (["--set", "thruster.max_steps=3"], ["unknown node 'thruster'", "thrusters"]),
    (["--set", "gpr.no_such=3"], ["unknown parameter 'no_such'", "t_limit"]),
    (["--set", "novalue"], ["NODE.PARAM=VALUE"]),
    (["--policy", "no_such.pt"], ["argument --policy", "khalasi, naive, go_to_goal, drift"]),
    (["--respawn", "thrusters"], ["argument --respawn", "gpr", "policy"]),
])
def test_mission_refuses_bad_arguments_before_anything_starts(tmp_path, capsys, args, names):
    from khalasi_bringup import mission

    out = tmp_path / "run"
    try:
        code = mission.main(["mission", *args, "--out", str(out), "--no-progress"])
    except SystemExit as e:         # argparse's own errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2, err
    line = _one_line(err)
    for n in names:
        assert n in line, line
    assert not out.exists()                            # no folder left behind


def test_mission_refuses_a_non_empty_out_folder(tmp_path, capsys):
    from khalasi_bringup import mission

    (tmp_path / "old.txt").write_text("x")
    assert mission.main(["mission", "--out", str(tmp_path), "--no-progress"]) == 2
    assert "argument --out" in _one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.txt"]


def test_mission_parameter_checks_widen_ints_for_float_parameters():
    from khalasi_bringup.mission_checks import check_node_params

    out = check_node_params({"thrusters": {"control_dt": 1, "max_steps": 300}}, "--set")
    assert out == {"thrusters": {"control_dt": 1.0, "max_steps": 300}}
    assert isinstance(out["thrusters"]["control_dt"], float)


@pytest.mark.parametrize("args, names", [
    (["--layouts", "zigzag"], ["argument --layouts", "'zigzag'", "vertical", "l_shaped", "grid", "random"]),
    (["--seed", "-1"], ["argument --seed", ">= 0"]),
    (["--episodes", "0"], ["argument --episodes", ">= 1"]),
    (["--flows", "no_such_flow"], ["argument --flows", "no_such_flow", "single_cylinder"]),
    (["--controllers", "no_such.pt"], ["argument --controllers", "astar"]),
])
def test_evaluate_refuses_bad_arguments_in_one_line(tmp_path, capsys, args, names):
    from khalasi_policy.evaluate import main

    try:
        code = main([*args, "--out", str(tmp_path / "ev")])
    except SystemExit as e:
        code = e.code
    line = _one_line(capsys.readouterr().err)
    assert code == 2, line
    for n in names:
        assert n in line, line
    assert not (tmp_path / "ev").exists()


def test_the_reynolds_number_the_config_accepts_is_the_one_the_solver_solves():
    from khalasi_flow_sim import make_flow

    with pytest.raises(ValueError, match="blows up.*reynolds <= 150"):
        make_flow("single_cylinder", reynolds=250)
    assert not math.isnan(make_flow("single_cylinder", reynolds=100, progress=False).velocity(
        [100.0], [30.0], 5.0)[0][0])


# --------------------------------------------------------------------------- a node dying mid-mission

def _mission_helpers():
    sys.path.insert(0, str(HERE))
    from test_bringup_mission import _kill_leftovers, _our_processes, _runner, _wait_stepping
    return _kill_leftovers, _our_processes, _runner, _wait_stepping


def _node_pid(run_dir: Path, module: bytes, our_processes) -> int:
    pids = [p for p in our_processes(str(run_dir / "params.yaml"))
            if module in Path(f"/proc/{p}/cmdline").read_bytes()]
    assert len(pids) == 1, pids
    return pids[0]


def _odom_count(run_dir: Path) -> int:
    import json
    try:
        return json.loads((run_dir / "logs" / "recorder_status.json").read_text())["messages"].get("/odom", 0)
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.slow
@pytest.mark.ros
def test_respawn_keeps_the_mission_going_when_the_gpr_and_the_policy_die(tmp_path):
    import json
    import signal
    import time

    from khalasi_msgs_py.testing import isolated_ros_env

    kill_leftovers, our_processes, runner, wait_stepping = _mission_helpers()
    run = tmp_path / "run"
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        # 400 steps: the second kill waits for the recorder's odometry count, which lags on a loaded machine;
        # the mission must outlast that wait or the policy node is gone before it is killed
        proc = runner(tmp_path, "--respawn", "--set", "thrusters.max_steps=400")
        try:
            wait_stepping(tmp_path, proc, steps=20)
            for module in (b"khalasi_gpr.node", b"khalasi_policy.node"):
                os.kill(_node_pid(run, module, our_processes), signal.SIGKILL)
                n = _odom_count(run)
                deadline = time.monotonic() + 90
                while _odom_count(run) < n + 20 and time.monotonic() < deadline and proc.poll() is None:
                    time.sleep(0.2)
            out, _ = proc.communicate(timeout=240)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            kill_leftovers(run)
    assert proc.returncode == 0, out
    assert "node gpr died with exit code -9: respawning it" in out
    assert "node policy died with exit code -9: respawning it" in out
    summary = json.loads((run / "summary.json").read_text())
    assert [e["node"] for e in summary["events"]] == ["gpr", "policy"]
    assert summary["result"]["steps"] >= 60 or summary["result"]["state"] != "running"
    assert "GPR ready" in (run / "logs" / "gpr.1.log").read_text()        # the new GPR, its window refilling


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize("victim, module", [("recorder", b"khalasi_bringup record")])
def test_a_dead_node_leaves_a_summary_naming_it_and_the_step_reached(tmp_path, victim, module):
    """The recorder here; a dead GPR's summary is checked in test_bringup_mission (one mission each)."""
    import json
    import signal

    from khalasi_msgs_py.testing import isolated_ros_env

    kill_leftovers, our_processes, runner, wait_stepping = _mission_helpers()
    run = tmp_path / "run"
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        proc = runner(tmp_path)
        try:
            wait_stepping(tmp_path, proc, steps=20)
            marker = str(run / ("params.yaml" if victim != "recorder" else "bag"))
            pids = [p for p in our_processes(marker) if module in Path(f"/proc/{p}/cmdline").read_bytes()
                    .replace(b"\0", b" ")]
            assert len(pids) == 1, pids
            os.kill(pids[0], signal.SIGKILL)
            out, _ = proc.communicate(timeout=90)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            kill_leftovers(run)
    assert proc.returncode == 1, out
    summary = json.loads((run / "summary.json").read_text())
    failure = summary["failure"]
    assert failure["node"] == victim and failure["exit_code"] == -9, failure
    assert failure["last_step"] >= 19 and failure["wall_s"] > 0
    if victim == "recorder":
        assert "reindex" in out and summary["recover"].startswith("python -m khalasi_bringup reindex")
        assert not summary["bag_finalised"]
    else:
        assert summary["bag_finalised"]


@pytest.mark.parametrize("cli, args, names", [
    ("analyze", ["no_such_bag"], ["argument bag", "not a bag folder"]),
    ("info", ["no_such_bag"], ["argument bag", "not a bag folder"]),
    ("reindex", ["no_such_bag"], ["argument bag", "not a bag folder"]),
    ("replay", ["no_such_bag"], ["argument bag", "not a bag folder"]),
    ("replay", ["BAG", "--rate", "-1"], ["argument --rate", "> 0"]),
    ("record", ["--out", "BAG"], ["argument --out", "exists already", "a new folder"]),
    ("record", ["--out", "NEW", "--meta", "novalue"], ["argument --meta", "KEY=VALUE"]),
    ("plot", ["double_gyre", "--out", "NEW.png", "--time", "nan"], ["argument --time", "finite"]),
    ("plot", ["double_gyre", "--out", "NEW.png", "--resolution", "0"], ["argument --resolution", "2..100000"]),
])
def test_the_bag_and_plot_commands_refuse_bad_arguments_in_one_line(tmp_path, capsys, cli, args, names):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"")
    args = [a.replace("BAG", str(bag)).replace("NEW", str(tmp_path / "new")) for a in args]
    before = sorted(tmp_path.rglob("*"))
    try:
        if cli == "plot":
            from khalasi_flow_sim.plot import main
            code = main(args)
        elif cli in ("info", "reindex"):
            from khalasi_bringup.bag_tools import main
            code = main([cli, *args], command=cli)
        else:
            import importlib
            mod = {"analyze": "analysis", "replay": "replay", "record": "recorder"}[cli]
            code = importlib.import_module(f"khalasi_bringup.{mod}").main([cli, *args])
    except SystemExit as e:
        code = e.code
    line = _one_line(capsys.readouterr().err)
    assert code == 2, line
    for n in names:
        assert n in line, line
    assert sorted(tmp_path.rglob("*")) == before          # nothing written
