"""The mission runner: one command runs a whole mission through the real node graph.

    python -m khalasi_bringup mission --flow single_cylinder --seed 0 [--params FILE.yaml]
                                      [--episodes N | --boats N] [--out runs/NAME] [--policy NAME_OR_FILE]
                                      [--domain-id D]

It starts the flow sim, GPR, policy and thrusters nodes and the recorder as
separate processes, once for the whole mission, each exactly as a user would
type it::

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
its own matches (``wait_odom_subscribers`` = the four odom listeners,
``wait_energy_subscribers`` = the recorder, as energy is not latched) and for
the other nodes' writers' (``wait_links`` from :data:`WRITER_LINKS`: each of
our nodes reports its publishers' matched subscriptions in its diagnostics).  It
runs the episode in lockstep, stops every process (SIGINT, then SIGTERM,
SIGKILL of its process group: no orphans, also on Ctrl-C), and prints the
summary: reached or why not, steps, both energy measures, wall time, steps/s,
messages recorded against the one-per-pose count the protocol publishes
(exactly: one more means another graph's messages got in).  The bag,
``trajectory.png`` and ``summary.json`` go into the output folder.  A node
that dies is reported by name with its last log lines, and ``summary.json``
is written for a failed or interrupted mission too (which node, its exit
code, when, the last step reached; for a killed recorder the ``reindex``
command that recovers the bag).  ``--respawn [gpr] [policy]`` restarts those
nodes when they die instead, and the mission goes on (the GPR window refills).
Arguments, the parameters file and every ``--set`` value (against each node's
own parameter table) are checked before anything starts: a mistake is one
line and exit code 2, no folder left (:mod:`.mission_checks`).  Lockstep
missions run the nodes in strict mode (``KHALASI_STRICT``): a bug in a
callback stops that node with a named failure instead of a stall.

The graph stays up for the whole mission.  With ``--episodes N`` the first
episode is the env's own (start, heading, start phase of ``seed``); when an
episode ends, the runner sends the goal of the env's episode for ``seed + i``
on ``goal_pose`` and the boat flies it from where it is (stamps go on, the GPR
window carries over): one bag, each episode reported.  With ``--boats N``
boat i runs under ``/boat<i>`` with its own flow sim (its own start phase),
GPR, policy and thrusters node and ``params_boat<i>.yaml``, flying the env's
episode for ``seed + i - 1``; boat 1's thrusters node owns ``/clock`` (the
others ``publish_clock:=false``); each boat steps its own lockstep, so its
result is exactly that of the solo mission with its seed; one recorder, one
bag, ``boat<i>/`` folders with each boat's summary and picture.  The graph
runs on a ROS domain this runner claims for itself (:mod:`khalasi_msgs_py.domains`), so
separate missions never hear each other; ``--domain-id`` joins a given one
(to watch it live in RViz / Foxglove).  Parameters files are written with
``/**/<node>`` keys, which apply in any namespace.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from dataclasses import asdict
from pathlib import Path

import yaml

from khalasi_msgs_py.cli import CliParser, UsageError, int_in
from khalasi_msgs_py.supervision import RosSession

from .mission_checks import NODE_MODULES
# The runner's parts, re-exported: users and tests reach them as ``mission.<name>``.
from .mission_params import (  # noqa: F401 - re-exports
    ALL_NODES, LOSSLESS_MEASUREMENT_WAIT_S, LOSSY_MEASUREMENT_WAIT_S, SHIPPED_PARAMS, derived_params,
    episode_setup, get_param, load_params, merge_params, sensor_waits, write_params)
from .mission_types import RESPAWNABLE, EpisodeResult, EpisodeSetup, MissionError
from .node_graph import Graph, fleet_namespaces, read_json, topic_in

#: topics one message per pose (step 0 .. final), with who publishes them
PER_POSE_TOPICS = {"/clock": "thrusters", "/odom": "thrusters", "/energy": "thrusters",
                   "/mission/status": "thrusters", "/flow/true": "flow_sim", "/flow/measured": "flow_sim",
                   "/flow/reconstruction": "gpr", "/flow/reconstruction/info": "gpr",
                   "/thrust/command": "policy"}
#: what must be in the graph before the clock owner starts: topic -> subscriber nodes
SUBSCRIBERS_BEFORE_START = {"/odom": ("flow_sim", "gpr", "policy", "khalasi_recorder"),
                            "/flow/measured": ("gpr", "policy"),
                            "/flow/reconstruction": ("policy",), "/flow/reconstruction/info": ("policy",)}
#: the writers' side of the same links, which only the writers see (their diagnostics ``links``
#: status): node -> per-pose topic it publishes -> the graph's readers (the recorder reads every one).
#: The thrusters node starts step 0 only once each writer reports them all (``wait_links``).
#: (Names as PER_POSE_TOPICS's, relative: this module does not import the contract at load time.)
WRITER_LINKS = {"flow_sim": {"flow/true": ("thrusters", "khalasi_recorder"),
                             "flow/measured": ("gpr", "policy", "khalasi_recorder")},
                "gpr": {"flow/reconstruction": ("policy", "khalasi_recorder"),
                        "flow/reconstruction/info": ("policy", "khalasi_recorder")},
                "policy": {"thrust/command": ("thrusters", "khalasi_recorder")}}


def writer_link_waits(own_flow_sim: bool = True) -> str:
    """The thrusters node's ``wait_links`` for the runner's graph (a user's flow driver reports no links)."""
    return ", ".join(f"{node}:{topic}>={len(readers)}" for node, topics in WRITER_LINKS.items()
                     if own_flow_sim or node != "flow_sim" for topic, readers in topics.items())


def run_graph(*, flow_name: str, flow, controller_spec: str, env_cfg, boats: list[list[EpisodeSetup]],
              base_params: dict, out: Path, overrides: dict | None = None, startup_timeout: float = 240.0,
              stall_timeout: float = 90.0, progress: bool = True, echo=print,
              flow_driver: tuple[str, list[str]] | None = None, domain_id: int | None = None, respawn=()
              ) -> list[list[EpisodeResult]]:
    """Fly every boat's episodes in one graph that stays up (see module docstring).

    ``boats[b]`` is boat b's list of episodes: the first one's start, heading, start phase and goal
    go into its parameters; each later one's goal is sent on ``goal_pose`` when the one before has
    ended, and is flown from where the boat is.  One boat runs without a namespace (the solo graph);
    a fleet puts boat b under ``/boat{b+1}`` with its own flow sim (its own start phase), GPR, policy
    and thrusters node, boat 1's thrusters node owning ``/clock``, and one recorder for all.
    ``flow_driver = (ros_node_name, argv)`` (one boat only) replaces the flow sim node by another
    publisher of ``flow/true`` + ``flow/measured`` (a sensor driver, a bag replayed with
    ``--trigger odom``); it is started under the name ``flow_sim``.  ``domain_id``: the ROS domain
    of the graph (default: the one in the environment).  Returns ``results[b][episode]``.
    """
    from khalasi_msgs_py import contract as c

    if flow_driver is not None and len(boats) != 1:
        raise MissionError("a flow driver replaces the flow sim of a single boat only")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        raise MissionError(f"{bag} exists already: choose a new --out folder")
    spaces = fleet_namespaces(len(boats))
    sensor = sensor_waits(base_params, overrides)
    params_files, params_of = {}, {}
    for b, (ns, episodes) in enumerate(zip(spaces, boats)):
        derived = derived_params(flow_name, flow, env_cfg, episodes[0], sensor=sensor)
        derived["thrusters"]["wait_links"] = writer_link_waits(own_flow_sim=flow_driver is None)
        if b > 0:
            derived["thrusters"]["publish_clock"] = False     # one /clock per graph: boat 1's
        params = merge_params(base_params, derived, overrides)
        params.setdefault("policy", {}).setdefault("ros__parameters", {})["policy"] = controller_spec
        f = out / (f"params_{ns}.yaml" if ns else "params.yaml")
        write_params(f, params)
        params_files[ns], params_of[ns] = f, params
    status_file = out / "logs" / "recorder_status.json"
    env = {}
    if not os.environ.get("ROS_LOG_DIR"):
        env["ROS_LOG_DIR"] = str((out / "logs" / "ros").resolve())
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    lockstep = str(get_param(params_of[spaces[0]], "thrusters", "mode", "lockstep")) == "lockstep"
    if lockstep and "KHALASI_STRICT" not in os.environ:
        # strict mode (node_utils.guarded): a bug in a callback is a named failure, not a 90 s stall
        env["KHALASI_STRICT"] = "1"
    graph = Graph(out / "logs", env, echo, respawn=respawn)
    py = sys.executable
    first = boats[0][0]
    meta = {"flow": flow_name, "seed": first.seed, "episode_index": first.index, "time_offset": repr(first.t0),
            "policy": controller_spec, "start": f"{first.start[0]!r},{first.start[1]!r}",
            "goal": f"{first.goal[0]!r},{first.goal[1]!r}", "start_yaw": repr(first.yaw),
            "boats": str(len(boats)), "episodes": str(len(boats[0]))}
    for ns, episodes in zip(spaces, boats):
        if ns:
            s0 = episodes[0]
            meta[f"{ns}.seed"], meta[f"{ns}.time_offset"] = str(s0.seed), repr(s0.t0)
    rec_argv = [py, "-m", "khalasi_bringup", "record", "--out", str(bag.resolve()), "--status-file",
                str(status_file.resolve())]
    for k, v in meta.items():
        rec_argv += ["--meta", f"{k}={v}"]
    if any(spaces):
        rec_argv += [c.CLOCK] + [topic_in(ns, t.name) for ns in spaces for t in c.TOPICS if t.name != c.CLOCK]
    per_pose = {topic_in(ns, t): who for ns in spaces for t, who in PER_POSE_TOPICS.items()
                if ns == spaces[0] or t != "/clock"}
    statuses: dict[str, list] = {ns: [] for ns in spaces}     # every status, in arrival order
    t_first: dict[tuple, float] = {}
    t_done: dict[tuple, float] = {}
    bar = None
    codes: dict = {}
    proc = {ns: (lambda name, ns=ns: f"{ns}_{name}" if ns else name) for ns in spaces}
    try:
        with RosSession("khalasi_mission", domain_id=domain_id) as ros:
            def status_cb(ns):
                def on_status(msg):
                    try:
                        st = c.msg_to_status(msg)
                    except c.ContractError:
                        return
                    now = time.monotonic()
                    t_first.setdefault((ns, st.episode), now)
                    statuses[ns].append(st)
                    if bar is not None and ns == spaces[0]:
                        done_steps = sum(s.step for s in statuses[ns] if s.done) + st.step
                        if done_steps > bar.n:
                            bar.update(done_steps - bar.n)
                    if st.done:
                        t_done.setdefault((ns, st.episode), now)
                return on_status

            goal_pubs = {}
            for ns in spaces:
                ros.node.create_subscription(c.topic_spec(c.MISSION_STATUS).msg_type,
                                             topic_in(ns, c.MISSION_STATUS), status_cb(ns),
                                             c.topic_spec(c.MISSION_STATUS).qos_profile)
                goal_pubs[ns] = ros.node.create_publisher(c.topic_spec(c.GOAL_POSE).msg_type,
                                                          topic_in(ns, c.GOAL_POSE),
                                                          c.topic_spec(c.GOAL_POSE).qos_profile)
            echo(f"starting the graph ({len(boats)} boat(s), {len(boats[0])} episode(s) each; logs in "
                 f"{out / 'logs'}):")
            graph.start("recorder", rec_argv)
            for ns in spaces:
                ros_args = ["--ros-args", "--params-file", str(params_files[ns].resolve())]
                if ns:
                    ros_args += ["-r", f"__ns:=/{ns}"]
                for name in ("flow_sim", "gpr", "policy"):
                    if name == "flow_sim" and flow_driver is not None:
                        graph.start(proc[ns](name), list(flow_driver[1]))
                    else:
                        graph.start(proc[ns](name), [py, "-m", NODE_MODULES[name], *ros_args])
            ros_names = {"flow_sim": flow_driver[0] if flow_driver else "flow_sim"}
            # wait for the graph: recorder matched to every non-clock-owner topic, subscribers in place
            deadline = time.monotonic() + startup_timeout
            while True:
                graph.check_alive()
                st = read_json(status_file) or {}
                pubs = st.get("publishers", {})
                missing = [t for t, who in per_pose.items() if who != "thrusters" and pubs.get(t, 0) < 1]
                for ns in spaces:
                    for topic, nodes in SUBSCRIBERS_BEFORE_START.items():
                        have = {i.node_name for i in ros.node.get_subscriptions_info_by_topic(topic_in(ns, topic))}
                        missing += [f"{n} on {topic_in(ns, topic)}" for n in (ros_names.get(x, x) for x in nodes)
                                    if n not in have]
                if not missing:
                    break
                if time.monotonic() > deadline:
                    raise MissionError(f"the graph did not come up in {startup_timeout} s; still waiting for "
                                       f"{', '.join(missing)}")
                ros.spin_once(0.1)
            for ns in spaces:
                ros_args = ["--ros-args", "--params-file", str(params_files[ns].resolve())]
                if ns:
                    ros_args += ["-r", f"__ns:=/{ns}"]
                graph.start(proc[ns]("thrusters"), [py, "-m", NODE_MODULES["thrusters"], *ros_args])
            max_steps = int(params_of[spaces[0]]["thrusters"]["ros__parameters"].get("max_steps", 1500))
            if progress:
                from tqdm import tqdm
                bar = tqdm(total=max_steps * len(boats[0]), desc="boat 1" if spaces[0] else "mission",
                           unit="step", mininterval=0.5, file=sys.stdout)
            n_episodes = len(boats[0])
            sent = {ns: 1 for ns in spaces}                    # episodes started (the first by parameters)

            def finals(ns):
                return {s.episode: s for s in statuses[ns] if s.done}

            last_progress, last_n = time.monotonic(), 0
            start_deadline = time.monotonic() + startup_timeout
            while not all(len(finals(ns)) >= n_episodes for ns in spaces):
                graph.check_alive()
                ros.spin_once(0.05)
                for ns, episodes in zip(spaces, boats):
                    fin = finals(ns)
                    if sent[ns] < n_episodes and (sent[ns] - 1) in fin:
                        # the next goal once the last pose's command is in: nothing of this episode is
                        # answered while the next one runs
                        answered = (read_json(status_file) or {}).get("messages", {}).get(
                            topic_in(ns, c.THRUST_COMMAND), 0)
                        if (goal_pubs[ns].get_subscription_count() < 1
                                or answered < sum(fin[e].step + 1 for e in range(sent[ns]))):
                            continue
                        g = episodes[sent[ns]].goal
                        goal_pubs[ns].publish(c.goal_to_msg(c.time_from_ns(0), *g))
                        echo(f"{'boat ' + ns[4:] + ': ' if ns else ''}episode {sent[ns]}: goal "
                             f"({g[0]:.2f}, {g[1]:.2f}) sent on goal_pose")
                        sent[ns] += 1
                n = sum(len(v) for v in statuses.values())
                if n != last_n:
                    last_n, last_progress = n, time.monotonic()
                elif n and time.monotonic() - last_progress > stall_timeout:
                    raise MissionError(f"the mission stalled for {stall_timeout} s; last log lines:\n"
                                       + "\n".join(f"  {p}:\n{graph.tail(p, 5)}" for p in graph.procs))
                elif not n and time.monotonic() > start_deadline:
                    raise MissionError(f"thrusters did not start stepping in {startup_timeout} s; last log "
                                       f"lines:\n{graph.tail(proc[spaces[0]]('thrusters'))}")
            if bar is not None:
                bar.close()
                bar = None
            final = {ns: finals(ns) for ns in spaces}
            n_pose = {ns: sum(final[ns][e].step + 1 for e in range(n_episodes)) for ns in spaces}
            # drain: the final poses' answers (flow, grid, command) reach the recorder
            drain_deadline = time.monotonic() + 10.0
            while time.monotonic() < drain_deadline:
                graph.check_alive()
                msgs = (read_json(status_file) or {}).get("messages", {})
                if all(msgs.get(topic_in(ns, t), 0) >= (n_pose[ns] if t != "/clock" else n_pose[spaces[0]])
                       for ns in spaces for t in PER_POSE_TOPICS if t != "/flow/measured"):
                    break
                ros.spin_once(0.05)
        node_procs = [proc[ns](n) for ns in spaces for n in ("thrusters", "policy", "gpr", "flow_sim")]
        codes = graph.stop(node_procs)
        codes.update(graph.stop(["recorder"], timeout=20.0))
    except BaseException:
        if bar is not None:
            bar.close()
        graph.stop([p for p in graph.procs if p != "recorder"], timeout=5.0)
        graph.stop(["recorder"], timeout=20.0)
        raise
    bad = {n: rc for n, rc in codes.items() if rc not in (0, None)}
    if bad:
        echo("warning: nodes exited with " + ", ".join(f"{n} {rc}" for n, rc in bad.items()))
    from .analysis import analyze, load_series, plot

    results: list[list[EpisodeResult]] = []
    fleet_view = {}
    for ns, episodes in zip(spaces, boats):
        series = load_series(bag, namespace=ns)
        res = analyze(bag, series=series)
        where = out if not ns else out / ns
        where.mkdir(parents=True, exist_ok=True)
        picture = plot(res, series, where / "trajectory.png", flow, episodes[0].t0)
        by_ep = {e["episode"]: e for e in res["episodes"]}
        recorded = {t: res["message_counts"].get(topic_in(ns, t), 0) for t in PER_POSE_TOPICS}
        expected = {t: n_pose[ns] if t != "/clock" else n_pose[spaces[0]] for t in PER_POSE_TOPICS}
        if ns and ns != spaces[0]:
            recorded.pop("/clock"), expected.pop("/clock")
        # exact: more than one message per pose means another graph's messages got in
        complete = all(recorded[t] == expected[t] for t in expected)
        if not complete:     # say so: a short bag would otherwise show only in summary.json
            echo(bag_shortfall(ns, recorded, expected))
        boat_results = []
        for i, setup in enumerate(episodes):
            fin = final[ns][i]
            ep = by_ep.get(i, {})
            wall = t_done.get((ns, i), math.nan) - t_first.get((ns, i), math.nan)
            r = EpisodeResult(
                index=setup.index, seed=setup.seed, flow=flow_name, policy=controller_spec, state=fin.state,
                reached=fin.state == "reached", steps=fin.step,
                thrust_impulse=float(ep.get("thrust_impulse", math.nan)),
                electrical=float(ep.get("electrical", math.nan)),
                path_length=float(ep.get("path_length", math.nan)), wall_s=float(wall),
                steps_per_s=float(fin.step / wall) if wall and wall > 0 else math.nan,
                recorded=recorded, expected=expected, complete=complete, out=str(where), bag=str(bag),
                picture=str(picture), setup=asdict(setup), node_exit_codes=codes, boat=ns)
            boat_results.append(r)
        summary = {"results": [asdict(r) for r in boat_results], "analysis": res}
        if len(episodes) == 1:
            summary = {"result": asdict(boat_results[0]), "analysis": res}
        (where / "summary.json").write_text(json.dumps(summary, indent=2))
        results.append(boat_results)
        fleet_view[ns] = (res, series)
    if len(spaces) > 1:
        from .analysis import plot_fleet

        plot_fleet(fleet_view, out / "trajectory.png", flow, boats[0][0].t0)
    return results


def run_episode(*, setup: EpisodeSetup, **kwargs) -> EpisodeResult:
    """One episode through its own graph (:func:`run_graph` with one boat and one episode)."""
    return run_graph(boats=[[setup]], **kwargs)[0][0]


# --------------------------------------------------------------------------- whole mission

def bag_shortfall(ns: str, recorded: dict, expected: dict) -> str:
    """The one-line warning for a bag whose per-pose topics do not hold one message per pose."""
    off = ", ".join(f"{t} {recorded.get(t, 0)} of {n}" for t, n in expected.items() if recorded.get(t, 0) != n)
    return f"warning: the bag is not complete{' for ' + ns if ns else ''}: {off} messages"


def run_mission(flow_name: str = "single_cylinder", seed: int = 0, params_path=None, episodes: int = 1,
                out=None, policy: str | None = None, overrides: dict | None = None, progress: bool = True,
                startup_timeout: float = 240.0, echo=print, boats: int = 1,
                domain_id: int | None = None, respawn=()) -> list[EpisodeResult]:
    """Run a mission in one graph that stays up: ``episodes`` goals in a row, or ``boats`` vessels at once.

    Episode i's goal is the env's episode i for ``seed + i``; the first episode is the env's own
    (start, heading, start phase), later ones are flown from where the boat is.  Boat b of a fleet
    flies the env's episode 0 for ``seed + b``, exactly as a solo mission with that seed.  The graph
    runs on a ROS domain claimed for this runner alone (:mod:`khalasi_msgs_py.domains`) unless ``domain_id`` is given.
    Returns the results boat by boat, episode by episode.
    """
    from khalasi_msgs_py.domains import claim_domain_id
    from .mission_checks import check_flow, check_node_params, check_out, check_policy

    if boats > 1 and episodes > 1:
        raise MissionError("--boats and --episodes > 1 together are not supported: a fleet flies one episode")
    # everything is checked before a folder is made or a node starts (UsageError: exit 2)
    try:
        base = load_params(params_path)
    except MissionError as e:
        raise UsageError(f"argument --params: {e}") from None
    base = check_node_params(base, f"argument --params {params_path or SHIPPED_PARAMS.name}", nested=True)
    overrides = check_node_params(overrides, "argument --set")
    spec = policy or get_param(base, "policy", "policy", "khalasi")
    out = Path(out or f"runs/mission_{flow_name}_seed{seed}")
    check_out(out)
    echo(f"loading policy {spec!r} and flow {flow_name!r} ...")
    _, env_cfg, _ = check_policy(spec)
    flow = check_flow(flow_name)
    out.mkdir(parents=True, exist_ok=True)
    # the nodes load the policy themselves; a relative path must survive their cwd (same) - keep absolute
    if Path(spec).exists():
        spec = str(Path(spec).resolve())
    if boats > 1:
        plan = [[episode_setup(flow, env_cfg, seed + b, 0)] for b in range(int(boats))]
    else:
        plan = [[episode_setup(flow, env_cfg, seed + i, i) for i in range(int(episodes))]]
    for ns, eps in zip(fleet_namespaces(len(plan)), plan):
        for s in eps:
            who = f"{ns}: " if ns else ""
            start = (f"start ({s.start[0]:.2f}, {s.start[1]:.2f}) heading {s.yaw:.3f} rad, start phase {s.t0:.2f} s"
                     if s is eps[0] else "from where the boat is")
            echo(f"{who}episode {s.index}: seed {s.seed}, {start}, goal ({s.goal[0]:.2f}, {s.goal[1]:.2f})")
    try:
        claim = claim_domain_id(domain_id)
        dom = claim.__enter__()
    except RuntimeError as e:
        raise MissionError(str(e)) from None
    t_start = time.monotonic()
    try:
        echo(f"ROS domain {dom}" + (" (claimed for this run)" if domain_id is None else ""))
        per_boat = run_graph(flow_name=flow_name, flow=flow, controller_spec=spec, env_cfg=env_cfg, boats=plan,
                             base_params=base, out=out, overrides=overrides, startup_timeout=startup_timeout,
                             progress=progress, echo=echo, domain_id=dom, respawn=respawn)
    except (MissionError, KeyboardInterrupt) as e:
        write_failure_summary(out, e, time.monotonic() - t_start, fleet_namespaces(len(plan)), echo)
        raise
    finally:
        claim.__exit__(None, None, None)
    events = read_json(out / "logs" / "events.json")
    summary = read_json(out / "summary.json")
    if events and summary is not None:      # respawns happened: the summary says so
        summary["events"] = events
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    results = [r for rs in per_boat for r in rs]
    for r in results:
        if r.boat:
            echo(f"{r.boat}:")
        for line in r.lines():
            echo(line)
    if len(results) > 1:
        ok = [r for r in results if r.reached]
        summ = {"episodes": len(results), "boats": len(plan), "success": len(ok) / len(results),
                "thrust_impulse_mean_success": (sum(r.thrust_impulse for r in ok) / len(ok)) if ok else None,
                "electrical_mean_success": (sum(r.electrical for r in ok) / len(ok)) if ok else None,
                "results": [asdict(r) for r in results]}
        summ = {**(read_json(out / "summary.json") or {}), **summ}   # keeps a single boat's bag analysis
        (out / "summary.json").write_text(json.dumps(summ, indent=2))
        echo(f"{len(ok)}/{len(results)} reached; summary in {out / 'summary.json'}")
    return results


def write_failure_summary(out: Path, err: BaseException, wall_s: float, spaces: list[str], echo=print) -> dict:
    """``summary.json`` for a mission that did not run to its end: what failed, when, the last step reached.

    The last step comes from the recorder's status file (odometry messages recorded - 1), so it is
    there even when the recorder itself died; a bag that was not finalised is named with the
    ``reindex`` command that recovers it.
    """
    from .bag import is_finalised

    msgs = (read_json(out / "logs" / "recorder_status.json") or {}).get("messages", {})
    last = {ns or "solo": msgs.get(topic_in(ns, "odom"), 0) - 1 for ns in spaces}
    bag = out / "bag"
    failure = {"error": str(err).splitlines()[0] if str(err) else type(err).__name__,
               "interrupted": isinstance(err, KeyboardInterrupt),
               "node": getattr(err, "node", None), "exit_code": getattr(err, "exit_code", None),
               "wall_s": round(float(wall_s), 3), "last_step": last if len(last) > 1 else last[spaces[0] or "solo"],
               "events": read_json(out / "logs" / "events.json") or []}
    try:
        finalised = bag.exists() and is_finalised(bag)
    except Exception:  # noqa: BLE001 - a bag too broken to inspect is not finalised
        finalised = False
    summary = {"failure": failure, "bag": str(bag), "bag_finalised": finalised}
    if bag.exists() and not finalised:
        summary["recover"] = f"python -m khalasi_bringup reindex {bag}"
        echo(f"the bag was not finalised: `python -m khalasi_bringup reindex {bag}` recovers what was recorded")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    echo(f"failure summary in {out / 'summary.json'}")
    return summary


def _parse_set(items: list[str]) -> dict:
    """``node.param=value`` (YAML value) -> {node: {param: value}}."""
    out: dict = {}
    for it in items:
        if "=" not in it or "." not in it.split("=", 1)[0]:
            raise UsageError(f"argument --set: needs NODE.PARAM=VALUE, got {it!r}")
        key, val = it.split("=", 1)
        node, param = key.split(".", 1)
        try:
            out.setdefault(node, {})[param] = yaml.safe_load(val)
        except yaml.YAMLError as e:
            raise UsageError(f"argument --set: {it!r}: the value is not YAML ({e.problem})") from None
    return out


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    ap = CliParser(prog="python -m khalasi_bringup mission", description=__doc__,
                   formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flow", default="single_cylinder", help="flow name or NetCDF file (default %(default)s)")
    ap.add_argument("--seed", type=int_in(0, 2**31 - 2), default=0,
                    help="episode i uses seed + i (default %(default)s)")
    ap.add_argument("--params", default=None, help=f"parameters YAML (default {SHIPPED_PARAMS.name} shipped)")
    ap.add_argument("--episodes", type=int, default=1,
                    help="goals flown one after another in one graph (later ones from where the boat is)")
    ap.add_argument("--boats", type=int, default=1,
                    help="vessels in one flow and one domain, boat i under /boat<i> flying seed + i - 1")
    ap.add_argument("--domain-id", type=int, default=None,
                    help="ROS domain of the graph (default: a free one claimed for this run, so that "
                         "separate missions never hear each other; give one to watch it live)")
    ap.add_argument("--out", default=None, help="output folder (default runs/mission_<flow>_seed<seed>)")
    ap.add_argument("--policy", default=None, help="override the parameters file's policy (name, file, "
                                                   "go_to_goal, drift)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override one node parameter, e.g. thrusters.max_steps=300 (repeatable)")
    ap.add_argument("--respawn", nargs="*", choices=RESPAWNABLE, default=None, metavar="NODE",
                    help=f"restart these nodes when they die so the mission goes on ({', '.join(RESPAWNABLE)}; "
                         "no names: both); the GPR window refills")
    ap.add_argument("--startup-timeout", type=float, default=240.0)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv[1:])
    if args.episodes < 1:
        print("error: --episodes must be >= 1", file=sys.stderr)
        return 2
    if args.boats < 1:
        print("error: --boats must be >= 1", file=sys.stderr)
        return 2
    if args.boats > 1 and args.episodes > 1:
        print("error: --boats and --episodes > 1 together are not supported", file=sys.stderr)
        return 2
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        print("error: --domain-id must be in 0..232", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    try:
        results = run_mission(args.flow, args.seed, args.params, args.episodes, args.out, args.policy,
                              _parse_set(args.set), progress=not args.no_progress,
                              startup_timeout=args.startup_timeout, boats=args.boats, domain_id=args.domain_id,
                              respawn=(RESPAWNABLE if args.respawn == [] else tuple(args.respawn or ())))
    except UsageError as e:         # nothing started, no folder left
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    except MissionError as e:
        print(f"mission failed: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mission interrupted: every node stopped, the bag was finalised", file=sys.stderr)
        return 130
    return 0 if results else 1


if __name__ == "__main__":
    sys.exit(main())
