"""Speed of the whole ROS node graph (issue 8 section 6): lockstep steps/s with recording, realtime latency.

Lockstep: one mission through flow_sim + GPR + policy + thrusters + recorder
(separate processes, exactly as ``python -m khalasi_bringup mission`` starts
them), ``--steps`` control steps (the episode's step limit; it may end sooner
if the vessel arrives or leaves).  steps/s = integrated steps / wall seconds
from the first to the final ``mission/status`` (start-up excluded).  Target:
>= 100 steps/s (a 1500-step episode in <= 15 s).

Realtime: the thrusters node in ``mode: realtime`` at ``--rt-dt`` s per step;
the latency of a step is the recorder's receive time of the ``thrust/command``
stamped t_k minus its receive time of the ``flow/measured`` stamped t_k (the
measurement -> GPR -> policy -> command path), and odom -> command for
comparison; p50 / p99 over the run.

The policy is the shipped one when it loads (``--policy`` to choose), else a
freshly initialised SAC network of the shipped architecture: the same compute
per step as a trained one.  The machine's load average is printed with the
numbers: on a shared 2-core machine other jobs slow the graph down.

    python benchmarks/graph.py [--flow double_gyre] [--steps 1500] [--rt-steps 200] [--rt-dt 0.1]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from khalasi_bringup import mission
from khalasi_bringup.bag import read_messages
from khalasi_msgs_py import contract as c
from khalasi_msgs_py.testing import isolated_ros_env


def _policy(spec: str | None, tmp: Path) -> str:
    from khalasi_policy.policy import PolicyLoadError, load_policy

    if spec:
        return spec
    try:
        load_policy("khalasi")
        return "khalasi"
    except PolicyLoadError:
        import torch

        from khalasi_policy.env import EnvConfig
        from khalasi_policy.policy import Policy, save_policy
        from khalasi_policy.sac import SAC, SACConfig

        torch.manual_seed(0)
        cfg = SACConfig(grid_size=EnvConfig().gpr.grid_size)
        path = tmp / "untrained.pt"
        save_policy(Policy(SAC(cfg), cfg, EnvConfig(), {"name": "untrained"}), path)
        print("(no shipped policy yet: an untrained SAC network of the shipped architecture)")
        return str(path)


def latencies(bag) -> dict[str, np.ndarray]:
    """Per-stamp latencies (s) from the recorder's receive times."""
    first: dict[str, dict[int, int]] = {"/flow/measured": {}, "/odom": {}, "/thrust/command": {}}
    for m in read_messages(bag, list(first)):
        first[m.topic].setdefault(c.stamp_ns(m.msg), m.log_time_ns)
    cmd = first["/thrust/command"]
    out = {}
    for src in ("/flow/measured", "/odom"):
        common = sorted(set(cmd) & set(first[src]))
        out[src] = np.array([(cmd[s] - first[src][s]) / 1e9 for s in common])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flow", default="double_gyre")
    ap.add_argument("--seed", type=int, default=2, help="seed 2: the untrained network runs the full 1500 steps")
    ap.add_argument("--steps", type=int, default=1500, help="lockstep step limit")
    ap.add_argument("--policy", default=None)
    ap.add_argument("--rt-steps", type=int, default=200, help="realtime steps (0 = skip)")
    ap.add_argument("--rt-dt", type=float, default=0.1, help="realtime control step, s")
    ap.add_argument("--out", default=None, help="keep the runs here (default: a temp dir)")
    ap.add_argument("--json", default=None, help="write the numbers to this file")
    args = ap.parse_args()

    tmp = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="khalasi-graph-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    spec = _policy(args.policy, tmp)
    quiet = lambda *a: None
    print(f"graph benchmark: flow {args.flow}, policy {spec}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load average before {os.getloadavg()[0]:.2f}")
    result = {"flow": args.flow, "policy": spec, "cores": os.cpu_count()}
    with isolated_ros_env(log_dir=tmp / "roslog"):
        (r,) = mission.run_mission(args.flow, args.seed, None, 1, tmp / "lockstep", spec, progress=True, echo=quiet,
                                   overrides={"thrusters": {"max_steps": args.steps}})
    result["lockstep"] = {"steps": r.steps, "state": r.state, "wall_s": r.wall_s, "steps_per_s": r.steps_per_s,
                          "complete": r.complete, "load_avg": os.getloadavg()[0]}
    print(f"lockstep with recording: {r.steps} steps ({r.state}) in {r.wall_s:.2f} s = {r.steps_per_s:.1f} steps/s "
          f"(target >= 100); 1500 steps would take {1500 / r.steps_per_s:.1f} s; all recorded: {r.complete}; "
          f"load average {os.getloadavg()[0]:.2f}")
    if args.rt_steps > 0:
        with isolated_ros_env(log_dir=tmp / "roslog_rt"):
            (rt,) = mission.run_mission(args.flow, args.seed, None, 1, tmp / "realtime", spec, progress=True,
                                        echo=quiet, overrides={"thrusters": {"mode": "realtime",
                                                                             "control_dt": args.rt_dt,
                                                                             "max_steps": args.rt_steps}})
        lat = latencies(rt.bag)
        result["realtime"] = {"dt": args.rt_dt, "steps": rt.steps, "state": rt.state,
                              "load_avg": os.getloadavg()[0]}
        for src, v in lat.items():
            p50, p99 = (float(np.percentile(v, q)) for q in (50, 99))
            result["realtime"][f"{src.strip('/').replace('/', '_')}_to_command_ms"] = {
                "p50": 1e3 * p50, "p99": 1e3 * p99, "max": 1e3 * float(v.max()), "n": int(v.size)}
            print(f"realtime ({args.rt_dt} s steps, {v.size} steps): {src} -> thrust/command latency "
                  f"p50 {1e3 * p50:.1f} ms, p99 {1e3 * p99:.1f} ms, max {1e3 * v.max():.1f} ms")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
