"""The node graph is the env: parity in lockstep, a swapped flow driver, clean stops, a dead node reported.

One mission (module fixture) runs the untrained-SAC policy file - a real CNN
on the real grid - through flow_sim + GPR + policy + thrusters + recorder on
the double gyre (no cache to build) for a whole episode; the tests compare it
with the gymnasium env, analyse its bag and replay it into a fresh GPR +
policy pair.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from khalasi_fixtures import untrained_policy_file

from khalasi_bringup import mission
from khalasi_bringup.analysis import load_series
from khalasi_bringup.bag import bag_info, is_finalised, read_messages, read_messages_mcap
from khalasi_flow_sim import make_flow
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import isolated_ros_env
from khalasi_policy.evaluation import evaluate_controller
from khalasi_policy.pilot import load_controller

FLOW, SEED = "double_gyre", 0

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One whole episode through the graph; returns (result, policy file, out dir)."""
    base = tmp_path_factory.mktemp("mission")
    pfile = untrained_policy_file(base / "untrained.pt")
    with isolated_ros_env(log_dir=base / "roslog"):
        (res,) = mission.run_mission(FLOW, SEED, None, 1, base / "run", str(pfile), progress=False,
                                     echo=lambda *a: None)
    return res, pfile, base / "run"


@pytest.mark.slow
def test_graph_reproduces_the_env_episode(run):
    res, pfile, out = run
    controller, cfg, _ = load_controller(str(pfile))
    (env,) = evaluate_controller(controller, make_flow(FLOW), cfg.layout, 1, SEED, cfg, trajectories=True)
    assert res.state == env["status"] and res.steps == env["steps"], (res, env["status"], env["steps"])
    assert res.steps > 50                         # a real episode, ended by the env's own rule
    traj = np.array(env["trajectory"])            # (steps + 1, 4): x, y, thrust left, right
    od = load_series(res.bag).odom
    assert len(od) == len(traj)
    assert od[0, 1:3].tolist() == env["start"]
    assert np.abs(od[:, 0] - np.arange(len(od)) * cfg.dt * 1e9).max() == 0
    dpos = np.hypot(od[:, 1] - traj[:, 0], od[:, 2] - traj[:, 1])
    assert dpos.max() < 1e-3, dpos.max()
    assert res.thrust_impulse == pytest.approx(env["thrust_impulse"], rel=1e-6)
    assert res.electrical == pytest.approx(env["electrical"], rel=1e-6)
    # the thrust the graph integrated is the thrust the env integrated, step by step
    en = load_series(res.bag).energy
    assert np.allclose(np.diff(en[:, 1]), cfg.dt * np.abs(traj[1:, 2:]).sum(1), rtol=1e-5, atol=1e-7)


def test_sensor_waits_are_long_only_where_no_sample_can_be_lost():
    base = mission.load_params(None)
    lossless = mission.sensor_waits(base)
    assert lossless["gpr"]["measurement_wait"] == mission.LOSSLESS_MEASUREMENT_WAIT_S
    # the policy's timeout outlasts both waits of a pose without a sample, so it is not zeroed first
    assert lossless["policy"]["input_timeout"] > 2 * lossless["policy"]["measurement_wait"]
    # a lossy simulated sensor says "no sample" for each lost one, so lockstep keeps the long wait
    assert mission.sensor_waits(base, {"flow_sim": {"dropout": 0.1}}) == lossless
    w = mission.sensor_waits(base, {"thrusters": {"mode": "realtime"}})
    assert w["gpr"]["measurement_wait"] == w["policy"]["measurement_wait"] == mission.LOSSY_MEASUREMENT_WAIT_S
    # a value in the parameters file or on the command line wins over the derived one
    flow, cfg = make_flow(FLOW), load_controller("go_to_goal")[1]
    derived = mission.derived_params(FLOW, flow, cfg, mission.episode_setup(flow, cfg, 0), sensor=lossless)
    merged = mission.merge_params(base, derived, {"gpr": {"measurement_wait": 0.5}})
    assert merged["gpr"]["ros__parameters"]["measurement_wait"] == 0.5
    assert merged["policy"]["ros__parameters"]["measurement_wait"] == mission.LOSSLESS_MEASUREMENT_WAIT_S


@pytest.mark.slow
def test_go_to_goal_is_bit_identical_to_the_env(tmp_path):
    """A controller that reads only the state vector sees no float32 grid: the graph equals the env exactly."""
    controller, cfg, _ = load_controller("go_to_goal")
    cfg = replace(cfg, max_steps=120)
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        (res,) = mission.run_mission(FLOW, 5, None, 1, tmp_path / "run", "go_to_goal", progress=False,
                                     overrides={"thrusters": {"max_steps": 120}}, echo=lambda *a: None)
    (env,) = evaluate_controller(controller, make_flow(FLOW), cfg.layout, 1, 5, cfg, trajectories=True)
    od = load_series(res.bag).odom
    traj = np.array(env["trajectory"])
    assert (res.state, res.steps) == (env["status"], env["steps"])
    assert res.steps > 50
    assert np.array_equal(od[:, 1:3], traj[:, :2])
    assert (res.thrust_impulse, res.electrical) == (env["thrust_impulse"], env["electrical"])


@pytest.mark.slow
def test_mission_summary_bag_and_picture(run):
    res, _, out = run
    assert res.complete, (res.recorded, res.expected)
    assert all(res.recorded[t] >= n for t, n in res.expected.items())
    assert res.expected["/odom"] == res.steps + 1
    assert res.steps_per_s > 5 and res.wall_s > 0
    assert Path(res.picture).stat().st_size > 20_000
    summary = json.loads((out / "summary.json").read_text())
    ep = summary["analysis"]["episodes"][0]
    assert (ep["state"], ep["steps"]) == (res.state, res.steps)
    # the bag: every contract topic, the run's metadata, both readers agree
    info = bag_info(res.bag)
    assert info.custom_data["flow"] == FLOW and float(info.custom_data["time_offset"]) == res.setup["t0"]
    n_a = sum(1 for _ in read_messages(res.bag, ["/odom", "/energy"]))
    n_b = sum(1 for _ in read_messages_mcap(res.bag, ["/odom", "/energy"]))
    assert n_a == n_b == 2 * (res.steps + 1)
    # every node process exited by itself on SIGINT
    assert res.node_exit_codes == {n: 0 for n in ("thrusters", "policy", "gpr", "flow_sim", "recorder")}
    params = (out / "params.yaml").read_text()
    assert "time_offset" in params and "start_yaw" in params


@pytest.mark.slow
def test_driver_swap_a_bag_replaces_the_flow_sim_and_gpr_policy_run_unchanged(run, tmp_path):
    """The flow sim node is replaced by an external publisher of the flow - the recorded bag, replayed as a
    lockstep sensor driver (``replay --trigger odom``) - and GPR, policy and thrusters run unchanged: the
    same episode, pose for pose, command for command.  The driver holds every 12th measured sample 0.8 s
    (a slow sensor, a loaded machine): the graph's waits must absorb that, not fly without the sample."""
    res, pfile, out = run
    controller, cfg, _ = load_controller(str(pfile))
    setup = mission.episode_setup(make_flow(FLOW), cfg, SEED, 0)
    driver = [sys.executable, "-m", "khalasi_bringup", "replay", res.bag, "--topics", c.FLOW_TRUE, c.FLOW_MEASURED,
              "--trigger", c.ODOM, "--delay", "0.8", "--delay-every", "12", "--delay-topics", c.FLOW_MEASURED]
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        swapped = mission.run_episode(flow_name=FLOW, flow=make_flow(FLOW), controller_spec=str(pfile), env_cfg=cfg,
                                      setup=setup, base_params=mission.load_params(None), out=tmp_path / "run",
                                      progress=False, echo=lambda *a: None, flow_driver=("khalasi_replay", driver))
    assert "khalasi_flow_sim" not in (tmp_path / "run" / "logs" / "flow_sim.log").read_text()
    assert (swapped.state, swapped.steps) == (res.state, res.steps)
    a, b = load_series(res.bag), load_series(swapped.bag)
    assert np.array_equal(a.odom, b.odom)

    def commands(series):
        out = {}
        for t, left, right in series.thrust:
            out.setdefault(int(t), (left, right))
        return out

    ca, cb = commands(a), commands(b)
    stamps = [k * 500_000_000 for k in range(res.steps + 1)]
    assert [cb[s] for s in stamps] == [ca[s] for s in stamps]
    assert (swapped.thrust_impulse, swapped.electrical) == (res.thrust_impulse, res.electrical)
    assert swapped.complete, (swapped.recorded, swapped.expected)


def _runner(tmp_path, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "khalasi_bringup", "mission", "--flow", FLOW, "--seed", "2",
                             "--policy", "go_to_goal", "--out", str(tmp_path / "run"), "--no-progress",
                             "--set", "thrusters.max_steps=20000", "--set", "thrusters.markers_every=0",
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, preexec_fn=_interactive_sigint)


def _interactive_sigint() -> None:
    """Give the runner the SIGINT of a terminal's foreground job (Ctrl-C raises KeyboardInterrupt).

    A test run started in the background of a non-interactive shell (``make test &``)
    inherits SIGINT ignored, and Python then never installs its handler: the
    runner would sit through the test's SIGINT (seen: three CI runs timed out).
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _kill_leftovers(run_dir: Path) -> list[int]:
    """SIGKILL any process of this run still alive (returned), so a failed test leaves no graph running.

    The nodes run in their own sessions, so killing the runner's process group
    misses them; a graph left stepping (seen once, max_steps 20000) loads the
    machine and can share a domain id with a later test.
    """
    pids = _our_processes(str(run_dir))
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return pids


def _our_processes(marker: str) -> list[int]:
    """pids of live processes whose command line mentions ``marker`` (the run's unique folder)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if marker in cmd:
                pids.append(int(d.name))
    return pids


def _wait_stepping(tmp_path, proc, steps=30, timeout=150):
    status = tmp_path / "run" / "logs" / "recorder_status.json"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stdout.read()
        try:
            if json.loads(status.read_text())["messages"].get("/odom", 0) >= steps:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.2)
    raise AssertionError("the mission did not start stepping")


@pytest.mark.slow
def test_ctrl_c_stops_every_node_and_finalises_the_bag(tmp_path):
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        proc = _runner(tmp_path)
        try:
            _wait_stepping(tmp_path, proc)
            assert len(_our_processes(str(tmp_path / "run"))) >= 6   # runner + 5 nodes
            os.kill(proc.pid, signal.SIGINT)
            out, _ = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            leftovers = _kill_leftovers(tmp_path / "run")
    assert proc.returncode == 130, out
    assert "interrupted" in out
    assert leftovers == []                    # every node had stopped by itself
    assert is_finalised(tmp_path / "run" / "bag")
    assert bag_info(tmp_path / "run" / "bag").topics["/odom"]["count"] >= 30


@pytest.mark.slow
def test_a_dead_node_is_reported_by_name_with_its_log(tmp_path):
    with isolated_ros_env(log_dir=tmp_path / "roslog"):
        proc = _runner(tmp_path)
        try:
            _wait_stepping(tmp_path, proc)
            gpr = [p for p in _our_processes(str(tmp_path / "run" / "params.yaml"))
                   if b"khalasi_gpr.node" in Path(f"/proc/{p}/cmdline").read_bytes()]
            assert len(gpr) == 1
            os.kill(gpr[0], signal.SIGKILL)
            out, _ = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            _kill_leftovers(tmp_path / "run")
    assert proc.returncode == 1, out
    assert "node gpr (python -m khalasi_gpr.node" in out and "died with exit code -9" in out
    assert "GPR ready" in out                     # its last log lines are shown
    assert _our_processes(str(tmp_path / "run")) == []
    assert is_finalised(tmp_path / "run" / "bag")
    failure = json.loads((tmp_path / "run" / "summary.json").read_text())["failure"]   # the record survives
    assert (failure["node"], failure["exit_code"]) == ("gpr", -9) and failure["last_step"] >= 29


def test_an_incomplete_bag_is_named_in_one_warning_line():
    from khalasi_bringup.mission import bag_shortfall
    line = bag_shortfall("/boat2", {"odom": 61, "energy": 60}, {"odom": 61, "energy": 61})
    assert line == "warning: the bag is not complete for /boat2: energy 60 of 61 messages"
    assert "\n" not in bag_shortfall("", {}, {"odom": 3, "/clock": 3})
