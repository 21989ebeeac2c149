"""The mission runner: one command runs a whole mission through the real node graph.

    python -m khalasi_bringup mission --flow single_cylinder --seed 0 [--params FILE.yaml]
                                      [--episodes N] [--out runs/NAME] [--policy NAME_OR_FILE]

For each episode it starts the flow sim, GPR, policy and thrusters nodes and
the recorder as separate processes, each exactly as a user would type it::

    python -m khalasi_flow_sim.node --ros-args --params-file runs/NAME/params.yaml
    python -m khalasi_gpr.node --ros-args --params-file runs/NAME/params.yaml
    python -m khalasi_policy.node --ros-args --params-file runs/NAME/params.yaml
    python -m khalasi_bringup record --out runs/NAME/bag --meta ...
    python -m khalasi_thrusters.node --ros-args --params-file runs/NAME/params.yaml

``params.yaml`` is the parameters file (default: the shipped
``khalasi_bringup/config/mission.yaml``) completed with what the seed and the
policy decide, so that the graph runs the same episode as the gymnasium env:

* start, goal, start phase t0 and initial heading: from
  :class:`khalasi_policy.env.NavigationCore` reset with the policy's env config
  and ``seeds=[seed + i]``, ``episode_index=[i]`` (what
  :func:`khalasi_policy.evaluation.evaluate_controller` does for episode i); t0 goes to the
  flow sim as ``time_offset``;
* domain bounds from the flow; control step, step limit, goal radius and the
  vessel from the policy's env config (thrusters); the GPR window and grid
  from ``env_config.gpr`` (GPR);
* the sensor waits (GPR and policy ``measurement_wait``, policy
  ``input_timeout``): see :func:`sensor_waits`.

A value already in the parameters file wins over the derived one.  The runner
starts the thrusters node (the clock owner) last, once the recorder has a
publisher on every topic the other nodes publish and every ``odom`` /
``flow/*`` subscriber is in the graph; the thrusters node itself then waits for
its own matches (``wait_odom_subscribers`` = the four odom listeners).  It
runs the episode in lockstep, stops every process (SIGINT, then SIGTERM,
SIGKILL of its process group: no orphans, also on Ctrl-C), and prints the
summary: reached or why not, steps, both energy measures, wall time, steps/s,
messages recorded against the one-per-pose count the protocol publishes.  The
bag, ``trajectory.png`` and ``summary.json`` go into the output folder (one
sub-folder per episode when ``--episodes`` > 1).  A node that dies is
reported by name with its last log lines.

Each episode gets a fresh graph: stamps restart at 0 and the flow's start
phase is a node parameter, exactly as a new env episode.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import shlex
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import yaml

from khalasi_msgs_py.supervision import NodeProcess, RosSession

SHIPPED_PARAMS = Path(__file__).parent / "config" / "mission.yaml"
NODE_MODULES = {"flow_sim": "khalasi_flow_sim.node", "gpr": "khalasi_gpr.node", "policy": "khalasi_policy.node",
                "thrusters": "khalasi_thrusters.node"}
#: topics one message per pose (step 0 .. final), with who publishes them
PER_POSE_TOPICS = {"/clock": "thrusters", "/odom": "thrusters", "/energy": "thrusters",
                   "/mission/status": "thrusters", "/flow/true": "flow_sim", "/flow/measured": "flow_sim",
                   "/flow/reconstruction": "gpr", "/flow/reconstruction/info": "gpr",
                   "/thrust/command": "policy"}
#: what must be in the graph before the clock owner starts: topic -> subscriber nodes
SUBSCRIBERS_BEFORE_START = {"/odom": ("flow_sim", "gpr", "policy", "khalasi_recorder"),
                            "/flow/measured": ("gpr", "policy"),
                            "/flow/reconstruction": ("policy",), "/flow/reconstruction/info": ("policy",)}


class MissionError(RuntimeError):
    """A mission could not run to its end (the message says which node and why)."""


@dataclass
class EpisodeSetup:
    index: int
    seed: int
    start: tuple
    goal: tuple
    t0: float
    yaw: float


@dataclass
class EpisodeResult:
    index: int
    seed: int
    flow: str
    policy: str
    state: str
    reached: bool
    steps: int
    thrust_impulse: float
    electrical: float
    path_length: float
    wall_s: float
    steps_per_s: float
    recorded: dict = field(default_factory=dict)     # topic -> messages in the bag
    expected: dict = field(default_factory=dict)     # topic -> one per pose
    complete: bool = True
    out: str = ""
    bag: str = ""
    picture: str = ""
    setup: dict = field(default_factory=dict)
    node_exit_codes: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        why = "reached the goal" if self.reached else f"did not reach the goal: {self.state}"
        short = [f"{t.lstrip('/')} {self.recorded.get(t, 0)}/{n}" for t, n in self.expected.items()]
        return [f"episode {self.index} (seed {self.seed}, {self.flow}, policy {self.policy}): {why}",
                f"  steps {self.steps}, thrust impulse {self.thrust_impulse:.2f} N s, "
                f"electrical {self.electrical:.1f} J, path {self.path_length:.1f} m",
                f"  wall {self.wall_s:.2f} s, {self.steps_per_s:.1f} steps/s",
                f"  messages recorded/published (one per pose): {'all complete' if self.complete else 'MISSING SOME'} ("
                + ", ".join(short) + ")",
                f"  bag: {self.bag}",
                f"  picture: {self.picture}"]


# --------------------------------------------------------------------------- parameters

def load_params(path=None) -> dict:
    p = Path(path) if path else SHIPPED_PARAMS
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise MissionError(f"cannot read parameters file {p}: {e}") from None
    if not isinstance(data, dict):
        raise MissionError(f"{p}: expected a mapping of node names to ros__parameters")
    for node, block in data.items():
        if not isinstance(block, dict) or "ros__parameters" not in block:
            raise MissionError(f"{p}: node {node!r} needs a 'ros__parameters' mapping")
    return data


def _get(params: dict, node: str, key: str, default=None):
    return ((params.get(node) or {}).get("ros__parameters") or {}).get(key, default)


def episode_setup(flow, env_cfg, seed: int, index: int = 0) -> EpisodeSetup:
    """The env's own episode i for ``seed``: start, goal, start phase and heading."""
    from khalasi_policy.env import NavigationCore

    core = NavigationCore([flow], 1, env_cfg)
    core.reset([0], seeds=[int(seed)], episode_index=[int(index)])
    return EpisodeSetup(int(index), int(seed), (float(core.start[0, 0]), float(core.start[0, 1])),
                        (float(core.goal[0, 0]), float(core.goal[0, 1])), float(core.t0[0]),
                        float(core.state.yaw[0]))


# Wall seconds the GPR and policy nodes wait for a pose's measured sample before going on without it.
# In a lockstep graph whose sensor drops nothing, every wet pose's sample does come, so waiting long costs
# nothing (only a final pose off the water waits it out, twice) and a loaded machine cannot make a node
# fly without a late sample: with 0.25 s a CI run's graph once left the domain a step after the env did.
# A sensor that drops samples keeps the short wait, or every dropout would stall the graph.
LOSSLESS_MEASUREMENT_WAIT_S = 2.0
LOSSY_MEASUREMENT_WAIT_S = 0.25


def sensor_waits(base: dict, overrides: dict | None = None) -> dict:
    """The waits for the measured sample, chosen by whether the graph can lose one (see above)."""
    merged = merge_params(base, {}, overrides)
    lockstep = str(_get(merged, "thrusters", "mode", "lockstep")) == "lockstep"
    lossless = lockstep and not float(_get(merged, "flow_sim", "dropout", 0.0) or 0.0) > 0
    wait = LOSSLESS_MEASUREMENT_WAIT_S if lossless else LOSSY_MEASUREMENT_WAIT_S
    # the policy hears of a dry pose's grid only after the GPR's wait, then waits its own
    return {"gpr": {"measurement_wait": wait},
            "policy": {"measurement_wait": wait, "input_timeout": 2 * wait + 2.0}}


def derived_params(flow_name: str, flow, env_cfg, setup: EpisodeSetup, odom_listeners: int = 4,
                   sensor: dict | None = None) -> dict:
    """Node parameters the seed, the flow and the policy's env config decide (plus ``sensor_waits``'s)."""
    v = env_cfg.vessel
    b = [float(x) for x in flow.bounds]
    g = env_cfg.gpr
    out = {
        "thrusters": {"start_x": setup.start[0], "start_y": setup.start[1], "start_yaw": setup.yaw,
                      "goal_x": setup.goal[0], "goal_y": setup.goal[1],
                      "x_min": b[0], "x_max": b[1], "y_min": b[2], "y_max": b[3],
                      "control_dt": float(env_cfg.dt), "max_steps": int(env_cfg.max_steps),
                      "goal_radius": float(env_cfg.goal_radius), "max_episodes": 1,
                      "wait_odom_subscribers": int(odom_listeners),
                      "max_thrust": float(v.max_thrust), "mass": float(v.mass),
                      "surge_damping": float(v.surge_damping), "arm": float(v.arm),
                      "yaw_inertia": float(v.yaw_inertia), "yaw_damping": float(v.yaw_damping),
                      "kinematic": bool(v.kinematic), "battery_voltage": float(v.battery_voltage),
                      "motor_resistance": float(v.motor_resistance)},
        "flow_sim": {"flow": flow_name, "time_offset": setup.t0, "seed": int(setup.seed) % (2**31 - 1),
                     "noise_std": float(env_cfg.sensor_noise)},
        "gpr": {"grid_size": int(g.grid_size), "extent": float(g.extent), "t_limit": int(g.t_limit),
                "length_scale": [float(x) for x in g.length_scale],
                "signal_std": [float(x) for x in g.signal_std], "noise_std": [float(x) for x in g.noise_std]},
        "policy": {},
    }
    for node, vals in (sensor or {}).items():
        out[node].update(vals)
    return out


def merge_params(base: dict, derived: dict, overrides: dict | None = None) -> dict:
    """``base`` (the file) wins over ``derived``; ``overrides`` (CLI) win over both."""
    out = copy.deepcopy(base)
    for node, vals in derived.items():
        rp = out.setdefault(node, {}).setdefault("ros__parameters", {})
        for k, val in vals.items():
            rp.setdefault(k, val)
    for node, vals in (overrides or {}).items():
        out.setdefault(node, {}).setdefault("ros__parameters", {}).update(vals)
    return out


# --------------------------------------------------------------------------- processes

def _display(argv: list[str], cwd: Path) -> str:
    shown = ["python" if i == 0 else a for i, a in enumerate(argv)]
    out = []
    for a in shown:
        try:
            p = Path(a)
            if p.is_absolute() and p.exists() and p.resolve().is_relative_to(cwd.resolve()):
                a = os.path.relpath(p, cwd)
        except (OSError, ValueError):
            pass
        out.append(shlex.quote(a))
    return " ".join(out)


class Graph:
    """The node processes of one episode, started and stopped together."""

    def __init__(self, log_dir: Path, env: dict, echo=print):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.procs: dict[str, object] = {}
        self.commands: dict[str, str] = {}
        self.echo = echo

    def start(self, name: str, argv: list[str]) -> None:
        full_env = dict(os.environ)
        full_env.update(self.env)
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        self.commands[name] = _display(argv, Path.cwd())
        self.echo(f"  $ {self.commands[name]}")
        self.procs[name] = NodeProcess(argv, full_env, self.log_dir / f"{name}.log")

    def dead(self) -> list[str]:
        return [n for n, p in self.procs.items() if not p.alive]

    def tail(self, name: str, n: int = 15) -> str:
        text = self.procs[name].log_text().rstrip().splitlines()
        return "\n".join("    | " + line for line in text[-n:])

    def check_alive(self) -> None:
        dead = self.dead()
        if dead:
            name = dead[0]
            rc = self.procs[name].returncode
            raise MissionError(f"node {name} ({self.commands[name]}) died with exit code {rc}; "
                               f"last log lines:\n{self.tail(name)}")

    def stop(self, names=None, timeout: float = 10.0) -> dict[str, int | None]:
        names = [n for n in (names or list(self.procs)) if n in self.procs]
        for n in names:                       # signal all first: they shut down in parallel
            p = self.procs[n]
            if p.alive:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + timeout
        for n in names:                       # then wait; stop() escalates (SIGTERM, SIGKILL) only if needed
            try:
                self.procs[n].proc.wait(max(0.0, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired
                pass
        return {n: self.procs[n].stop(timeout=2.0) for n in names}


# --------------------------------------------------------------------------- one episode

def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_episode(*, flow_name: str, flow, controller_spec: str, env_cfg, setup: EpisodeSetup, base_params: dict,
                out: Path, overrides: dict | None = None, startup_timeout: float = 240.0,
                stall_timeout: float = 90.0, progress: bool = True, echo=print,
                flow_driver: tuple[str, list[str]] | None = None) -> EpisodeResult:
    """Run one episode through the node graph (see module docstring).

    ``flow_driver = (ros_node_name, argv)`` replaces the flow sim node by another
    publisher of ``flow/true`` + ``flow/measured`` (a sensor driver, a bag replayed
    with ``--trigger odom``); it is started under the name ``flow_sim``.
    """
    from khalasi_msgs_py import contract as c

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        raise MissionError(f"{bag} exists already: choose a new --out folder")
    derived = derived_params(flow_name, flow, env_cfg, setup, sensor=sensor_waits(base_params, overrides))
    params = merge_params(base_params, derived, overrides)
    params.setdefault("policy", {}).setdefault("ros__parameters", {})["policy"] = controller_spec
    params_file = out / "params.yaml"
    params_file.write_text("# written by python -m khalasi_bringup mission\n"
                           + yaml.safe_dump(params, sort_keys=False))
    status_file = out / "logs" / "recorder_status.json"
    env = {}
    if not os.environ.get("ROS_LOG_DIR"):
        env["ROS_LOG_DIR"] = str((out / "logs" / "ros").resolve())
    graph = Graph(out / "logs", env, echo)
    py = sys.executable
    ros_file = ["--ros-args", "--params-file", str(params_file.resolve())]
    meta = {"flow": flow_name, "seed": setup.seed, "episode_index": setup.index, "time_offset": repr(setup.t0),
            "policy": controller_spec, "start": f"{setup.start[0]!r},{setup.start[1]!r}",
            "goal": f"{setup.goal[0]!r},{setup.goal[1]!r}", "start_yaw": repr(setup.yaw)}
    rec_argv = [py, "-m", "khalasi_bringup", "record", "--out", str(bag.resolve()), "--status-file",
                str(status_file.resolve())]
    for k, v in meta.items():
        rec_argv += ["--meta", f"{k}={v}"]
    statuses: list = []
    t_first = t_done = None
    bar = None
    codes: dict = {}
    try:
        with RosSession("khalasi_mission") as ros:
            def on_status(msg):
                nonlocal t_first, t_done
                try:
                    st = c.msg_to_status(msg)
                except c.ContractError:
                    return
                now = time.monotonic()
                if t_first is None:
                    t_first = now
                statuses.append(st)
                if bar is not None and st.step > bar.n:
                    bar.update(st.step - bar.n)
                if st.done and t_done is None:
                    t_done = now

            c.make_subscription(ros.node, c.MISSION_STATUS, on_status)
            echo(f"starting the graph for episode {setup.index} (logs in {out / 'logs'}):")
            graph.start("recorder", rec_argv)
            for name in ("flow_sim", "gpr", "policy"):
                if name == "flow_sim" and flow_driver is not None:
                    graph.start(name, list(flow_driver[1]))
                else:
                    graph.start(name, [py, "-m", NODE_MODULES[name], *ros_file])
            ros_names = {"flow_sim": flow_driver[0] if flow_driver else "flow_sim"}
            # wait for the graph: recorder matched to every non-clock-owner topic, subscribers in place
            deadline = time.monotonic() + startup_timeout
            waiting_for = "?"
            while True:
                graph.check_alive()
                st = _read_json(status_file) or {}
                pubs = st.get("publishers", {})
                missing = [t for t, who in PER_POSE_TOPICS.items() if who != "thrusters" and pubs.get(t, 0) < 1]
                for topic, nodes in SUBSCRIBERS_BEFORE_START.items():
                    have = {i.node_name for i in ros.node.get_subscriptions_info_by_topic(topic)}
                    missing += [f"{n} on {topic}" for n in (ros_names.get(x, x) for x in nodes) if n not in have]
                if not missing:
                    break
                waiting_for = ", ".join(missing)
                if time.monotonic() > deadline:
                    raise MissionError(f"the graph did not come up in {startup_timeout} s; still waiting for "
                                       f"{waiting_for}")
                ros.spin_once(0.1)
            graph.start("thrusters", [py, "-m", NODE_MODULES["thrusters"], *ros_file])
            max_steps = int(params["thrusters"]["ros__parameters"].get("max_steps", 1500))
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=max_steps, desc=f"episode {setup.index}", unit="step", mininterval=0.5,
                           file=sys.stdout)
            last_progress, last_n = time.monotonic(), 0
            start_deadline = time.monotonic() + startup_timeout
            while t_done is None:
                graph.check_alive()
                ros.spin_once(0.05)
                if len(statuses) != last_n:
                    last_n, last_progress = len(statuses), time.monotonic()
                elif statuses and time.monotonic() - last_progress > stall_timeout:
                    raise MissionError(f"the mission stalled at step {statuses[-1].step} for {stall_timeout} s; "
                                       "last log lines:\n" + "\n".join(f"  {n}:\n{graph.tail(n, 5)}"
                                                                       for n in graph.procs))
                elif not statuses and time.monotonic() > start_deadline:
                    raise MissionError(f"thrusters did not start stepping in {startup_timeout} s; last log "
                                       f"lines:\n{graph.tail('thrusters')}")
            if bar is not None:
                bar.update(max(0, statuses[-1].step - bar.n))
                bar.close()
                bar = None
            final = statuses[-1]
            n_pose = final.step + 1
            # drain: the final pose's answers (flow, grid, command) reach the recorder
            drain_deadline = time.monotonic() + 10.0
            while time.monotonic() < drain_deadline:
                graph.check_alive()
                msgs = (_read_json(status_file) or {}).get("messages", {})
                if all(msgs.get(t, 0) >= n_pose for t in PER_POSE_TOPICS if t != "/flow/measured"):
                    break
                ros.spin_once(0.05)
            wall = (t_done - t_first) if (t_done and t_first) else math.nan
        codes = graph.stop(["thrusters", "policy", "gpr", "flow_sim"])
        codes.update(graph.stop(["recorder"], timeout=20.0))
    except BaseException:
        if bar is not None:
            bar.close()
        graph.stop(["thrusters", "policy", "gpr", "flow_sim"], timeout=5.0)
        graph.stop(["recorder"], timeout=20.0)
        raise
    bad = {n: rc for n, rc in codes.items() if rc not in (0, None)}
    if bad:
        echo("warning: nodes exited with " + ", ".join(f"{n} {rc}" for n, rc in bad.items()))
    from .analysis import analyze, load_series, plot

    series = load_series(bag)
    res = analyze(bag, series=series)
    picture = plot(res, series, out / "trajectory.png", flow, setup.t0)
    ep = res["episodes"][0] if res["episodes"] else {}
    recorded = {t: res["message_counts"].get(t, 0) for t in PER_POSE_TOPICS}
    expected = {t: n_pose for t in PER_POSE_TOPICS}
    # the sensor measures only where there is water (a final pose off the domain / on land has none)
    expected["/flow/measured"] = series.wet_poses
    if float(params["flow_sim"]["ros__parameters"].get("dropout", 0.0) or 0.0) > 0:
        expected.pop("/flow/measured")
    result = EpisodeResult(
        index=setup.index, seed=setup.seed, flow=flow_name, policy=controller_spec, state=final.state,
        reached=final.state == "reached", steps=final.step, thrust_impulse=float(ep.get("thrust_impulse", math.nan)),
        electrical=float(ep.get("electrical", math.nan)), path_length=float(ep.get("path_length", math.nan)),
        wall_s=float(wall), steps_per_s=float(final.step / wall) if wall and wall > 0 else math.nan,
        recorded=recorded, expected=expected, complete=all(recorded[t] >= expected[t] for t in expected),
        out=str(out), bag=str(bag), picture=str(picture), setup=asdict(setup), node_exit_codes=codes)
    (out / "summary.json").write_text(json.dumps({"result": asdict(result), "analysis": res}, indent=2))
    return result


# --------------------------------------------------------------------------- whole mission

def run_mission(flow_name: str = "single_cylinder", seed: int = 0, params_path=None, episodes: int = 1,
                out=None, policy: str | None = None, overrides: dict | None = None, progress: bool = True,
                startup_timeout: float = 240.0, echo=print) -> list[EpisodeResult]:
    from khalasi_flow_sim import make_flow
    from khalasi_policy.pilot import load_controller

    base = load_params(params_path)
    spec = policy or _get(base, "policy", "policy", "khalasi")
    out = Path(out or f"runs/mission_{flow_name}_seed{seed}")
    if out.exists() and any(out.iterdir()):
        raise MissionError(f"{out} exists and is not empty: choose a new --out folder")
    out.mkdir(parents=True, exist_ok=True)
    echo(f"loading policy {spec!r} and flow {flow_name!r} ...")
    try:
        _, env_cfg, _ = load_controller(spec)
    except Exception as e:  # noqa: BLE001 - PolicyLoadError and friends: say it plainly
        raise MissionError(f"cannot load policy {spec!r}: {e}") from None
    flow = make_flow(flow_name)
    # the nodes load the policy themselves; a relative path must survive their cwd (same) - keep absolute
    if Path(spec).exists():
        spec = str(Path(spec).resolve())
    results = []
    for i in range(int(episodes)):
        setup = episode_setup(flow, env_cfg, seed + i, i)
        ep_out = out if episodes == 1 else out / f"episode_{i:03d}"
        echo(f"episode {i}: seed {setup.seed}, start ({setup.start[0]:.2f}, {setup.start[1]:.2f}) "
             f"heading {setup.yaw:.3f} rad, goal ({setup.goal[0]:.2f}, {setup.goal[1]:.2f}), "
             f"start phase {setup.t0:.2f} s")
        r = run_episode(flow_name=flow_name, flow=flow, controller_spec=spec, env_cfg=env_cfg, setup=setup,
                        base_params=base, out=ep_out, overrides=overrides, startup_timeout=startup_timeout,
                        progress=progress, echo=echo)
        for line in r.lines():
            echo(line)
        results.append(r)
    if episodes > 1:
        ok = [r for r in results if r.reached]
        summ = {"episodes": len(results), "success": len(ok) / len(results),
                "thrust_impulse_mean_success": (sum(r.thrust_impulse for r in ok) / len(ok)) if ok else None,
                "electrical_mean_success": (sum(r.electrical for r in ok) / len(ok)) if ok else None,
                "results": [asdict(r) for r in results]}
        (out / "summary.json").write_text(json.dumps(summ, indent=2))
        echo(f"{len(ok)}/{len(results)} reached; summary in {out / 'summary.json'}")
    return results


def _parse_set(items: list[str]) -> dict:
    """``node.param=value`` (YAML value) -> {node: {param: value}}."""
    out: dict = {}
    for it in items:
        if "=" not in it or "." not in it.split("=", 1)[0]:
            raise MissionError(f"--set needs node.param=value, got {it!r}")
        key, val = it.split("=", 1)
        node, param = key.split(".", 1)
        out.setdefault(node, {})[param] = yaml.safe_load(val)
    return out


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m khalasi_bringup mission", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flow", default="single_cylinder", help="flow name or NetCDF file (default %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="episode i uses seed + i (default %(default)s)")
    ap.add_argument("--params", default=None, help=f"parameters YAML (default {SHIPPED_PARAMS.name} shipped)")
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--out", default=None, help="output folder (default runs/mission_<flow>_seed<seed>)")
    ap.add_argument("--policy", default=None, help="override the parameters file's policy (name, file, "
                                                   "go_to_goal, drift)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override one node parameter, e.g. thrusters.max_steps=300 (repeatable)")
    ap.add_argument("--startup-timeout", type=float, default=240.0)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv[1:])
    if args.episodes < 1:
        print("error: --episodes must be >= 1", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    try:
        results = run_mission(args.flow, args.seed, args.params, args.episodes, args.out, args.policy,
                              _parse_set(args.set), progress=not args.no_progress,
                              startup_timeout=args.startup_timeout)
    except MissionError as e:
        print(f"mission failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mission interrupted: every node stopped, the bag was finalised", file=sys.stderr)
        return 130
    return 0 if results else 1


if __name__ == "__main__":
    sys.exit(main())
