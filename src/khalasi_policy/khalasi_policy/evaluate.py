"""Command line evaluation: any controllers x flows x layouts, in parallel, to JSON/CSV/markdown.

    python -m khalasi_policy.evaluate --controllers khalasi astar go_to_goal \\
        --flows single_cylinder double_gyre ../shared/data/ocean/noaa_rtofs_washington_2024-10.nc \\
        --layouts vertical l_shaped --episodes 50 --seed 0 --workers 2 --out results/eval

Controllers (:func:`make_controller`): ``khalasi`` and ``naive`` (the shipped
policies), any policy file path (``*.pt``), ``astar`` (the paper's graph
baseline), ``astar_dijkstra`` (the same plans by scipy's Dijkstra),
``astar_los`` (waypoints kept in sight over water, so it does not cut a coast's corner),
``astar_fixed`` (one through-water speed, 0.6 m/s, for every edge),
``go_to_goal`` (cruise duty 0.25; ``go_to_goal:0.35`` another), ``drift`` and
``oracle`` (the energy oracle's rollout; one dynamic programme per episode, slow).
Flows (:func:`load_flow`): the shipped names (``single_cylinder``, ``double_cylinder``, ``oscillating_cylinder``,
``double_gyre``, ``quad_gyre``) or a NetCDF path, loaded the paper's way
(2x refined in space and time) and rescaled to the training flows' scale
(300 m wide, 0.8 m/s peak) unless ``--ocean-native``.

Every (controller, flow, layout) job is split into chunks of ``--chunk``
episodes run by ``--workers`` processes (``--backend local``) or as Ray tasks
(``--backend ray``: a local Ray of ``--workers`` CPUs, default all, or the
cluster at ``--address``; see :mod:`khalasi_policy.backends`);
``evaluate_controller(..., first_episode=k)`` makes the chunked records identical to one
call's, and the episode seeds, not the worker, decide an episode, so both
backends give the same records.  Writes ``records.json``
(every episode), ``summary.csv`` and ``summary.md`` under ``--out``.
Policies are evaluated under the env configuration they were trained with
(observation and GPR grid), baselines under the default one; the vessel,
dt, step limit and goal radius must agree (checked).
"""
from __future__ import annotations

import csv
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np

from .env import EnvConfig
from .evaluation import evaluate_controller, summarize

BASELINES = ("astar", "astar_dijkstra", "astar_los", "astar_fixed", "go_to_goal", "drift", "oracle")
POLICIES = ("khalasi", "naive")
OCEAN_SCALE = (300.0, 0.8)   # m wide, m/s peak: the training flows' scale


def make_controller(name: str, oracle_config=None):
    """(controller, env config) for a controller name or policy path (see module docstring)."""
    from .oracle import OracleConfig, OracleController
    from .planning import AStarConfig, AStarController
    from .controllers import DriftController, GoToGoalController

    if name == "astar":
        return AStarController(), EnvConfig()
    if name == "astar_dijkstra":
        return AStarController(AStarConfig(method="dijkstra")), EnvConfig()
    if name == "astar_los":     # waypoints kept in sight over water: the generalisation benchmark's reference
        return AStarController(AStarConfig(line_of_sight=True, clearance=2.0)), EnvConfig()
    if name == "astar_fixed":   # the classical constant-speed planner (edge energy = c_s x time)
        return AStarController(AStarConfig(speeds=(0.6,))), EnvConfig()
    if name == "go_to_goal":
        return GoToGoalController(), EnvConfig()
    if name.startswith("go_to_goal:"):      # go_to_goal:CRUISE, the cruise duty in (0, 1]
        try:
            cruise = float(name.split(":", 1)[1])
        except ValueError:
            cruise = float("nan")
        if not 0.0 < cruise <= 1.0:
            raise ValueError(f"{name!r}: expected go_to_goal:CRUISE with a cruise duty in (0, 1]")
        return GoToGoalController(cruise=cruise), EnvConfig()
    if name == "drift":
        return DriftController(), EnvConfig()
    if name == "oracle":
        return OracleController(oracle_config or OracleConfig()), EnvConfig()
    from .policy import load_policy
    pol = load_policy(name)
    check_comparable(pol.env_config, name)
    return pol, pol.env_config


def check_comparable(cfg: EnvConfig, name: str) -> None:
    """Raise unless ``cfg`` has the default vessel, dt, step limit and goal radius (comparable energies)."""
    ref = EnvConfig()
    for key in ("dt", "max_steps", "goal_radius", "vessel"):
        if getattr(cfg, key) != getattr(ref, key):
            raise ValueError(f"{name}: trained with {key}={getattr(cfg, key)!r}, the evaluation uses "
                             f"{getattr(ref, key)!r}; energies would not be comparable")


def flow_label(spec: str) -> str:
    return Path(spec).stem if spec.endswith((".nc", ".nc4", ".cdf")) or os.sep in spec else spec


def load_flow(spec: str, ocean_native: bool = False):
    """A shipped flow by name, a family world or wake (``family:SEED``, ``wake:SEED``), or a NetCDF file loaded
    the paper's way (see module docstring)."""
    from khalasi_flow_sim import make_flow

    if spec in ("single_cylinder", "double_cylinder", "oscillating_cylinder"):
        return make_flow(spec, progress=False)
    if spec in ("double_gyre", "quad_gyre") or spec.startswith("family:"):
        return make_flow(spec)
    if spec.startswith("wake:"):                # a training-family wake: its seed draws everything
        return make_flow(spec, progress=False)
    kw = {"refine": 2, "time_refine": 2}
    if not ocean_native:
        kw["rescale_to"] = OCEAN_SCALE
    return make_flow(spec, **kw)


# ---- worker side ------------------------------------------------------------------------------
_FLOWS: dict = {}
_CONTROLLERS: dict = {}


def _init_worker(quiet_flows: bool = True):
    """One torch thread per process; flow-loader warnings are shown once, by the parent's check."""
    import warnings

    import torch
    torch.set_num_threads(1)
    if quiet_flows:
        from khalasi_flow_sim.netcdf import FlowWarning
        warnings.filterwarnings("ignore", category=FlowWarning)


def run_chunk(controller: str, flow: str, layout: str, first: int, n: int, seed: int,
              trajectories: bool = False, ocean_native: bool = False, extra: bool = True,
              max_steps: int | None = None):
    """Evaluate episodes ``first .. first + n - 1`` of one job; returns (records, seconds, extras)."""
    key = (flow, ocean_native)
    if key not in _FLOWS:
        _FLOWS[key] = load_flow(flow, ocean_native)
    if controller not in _CONTROLLERS:
        _CONTROLLERS[controller] = make_controller(controller)
    ctl, cfg = _CONTROLLERS[controller]
    if max_steps is not None:
        cfg = replace(cfg, max_steps=int(max_steps))
    t0 = time.perf_counter()
    recs = evaluate_controller(ctl, _FLOWS[key], layout, n, seed=seed, config=cfg, trajectories=trajectories,
                    first_episode=first)
    secs = time.perf_counter() - t0
    extras = {}
    if extra and hasattr(ctl, "replan_ms"):
        extras["replan_ms"] = list(ctl.replan_ms)
        ctl.replan_ms.clear()
    if extra and hasattr(ctl, "values"):
        for r, v, s in zip(recs, ctl.values, ctl.solve_seconds):
            r["oracle_value"] = float(v)
            r["oracle_solve_s"] = float(s)
    for r in recs:
        r.update(controller=controller, flow=flow_label(flow), layout=layout)
    return recs, secs, extras


def run_jobs(jobs, episodes, seed: int = 0, workers: int = 1, chunk: int = 10, trajectories: bool = False,
             ocean_native: bool = False, desc: str = "evaluate", max_steps: int | None = None,
             first_episode: int = 0, backend: str = "local", address: str | None = None):
    """Run (controller, flow, layout) jobs of ``episodes`` each; returns (records, timing dict).

    Episodes are ``first_episode .. first_episode + episodes - 1`` of ``seed``
    (identical to the same episodes of a run from 0).

    ``episodes`` is an int or a dict job -> int.  Chunks are spread over
    ``workers`` processes (1 = in this process) with one tqdm bar over episodes.
    ``max_steps`` overrides the step limit (default: each controller's config).
    ``backend="ray"`` runs the same chunks as Ray tasks (``workers`` > 1 caps a
    local Ray's CPUs; ``address`` joins a cluster): the same records.
    """
    from tqdm import tqdm

    tasks = []
    for job in jobs:
        n = episodes[job] if isinstance(episodes, dict) else int(episodes)
        for first in range(0, n, chunk):
            tasks.append((*job, first_episode + first, min(chunk, n - first)))
    total = sum(t[4] for t in tasks)
    records, timing, replan = [], {}, []
    bar = tqdm(total=total, desc=desc, unit="ep", file=sys.stderr, dynamic_ncols=True)

    def collect(task, result):
        recs, secs, extras = result
        records.extend(recs)
        k = "/".join(task[:3])
        timing[k] = timing.get(k, 0.0) + secs
        replan.extend(extras.get("replan_ms", []))
        bar.update(task[4])

    kw = dict(seed=seed, trajectories=trajectories, ocean_native=ocean_native, max_steps=max_steps)
    if backend == "ray":
        from .backends import ray_map
        for i, result in ray_map(run_chunk, [(t, kw) for t in tasks], init=_init_worker, address=address,
                                 num_cpus=workers if workers > 1 else None):
            collect(tasks[i], result)
    elif workers <= 1:
        _init_worker(quiet_flows=False)
        for task in tasks:
            collect(task, run_chunk(*task, seed=seed, trajectories=trajectories, ocean_native=ocean_native,
                                    max_steps=max_steps))
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
            futs = {pool.submit(run_chunk, *task, seed=seed, trajectories=trajectories,
                                ocean_native=ocean_native, max_steps=max_steps): task for task in tasks}
            for fut in as_completed(futs):
                collect(futs[fut], fut.result())
    bar.close()
    records.sort(key=lambda r: (r["controller"], r["flow"], r["layout"], r["episode_index"]))
    if replan:
        timing["astar_replan_ms_mean"] = float(np.mean(replan))
        timing["astar_replan_ms_p95"] = float(np.percentile(replan, 95))
        timing["astar_replans"] = len(replan)
    return records, timing


# ---- outputs ----------------------------------------------------------------------------------
def group_summaries(records) -> list[dict]:
    """One summary row per (controller, flow, layout)."""
    groups: dict = {}
    for r in records:
        groups.setdefault((r["controller"], r["flow"], r["layout"]), []).append(r)
    rows = []
    for (c, f, l), recs in sorted(groups.items()):
        s = summarize(recs)
        row = {"controller": c, "flow": f, "layout": l, **{k: v for k, v in s.items() if k != "statuses"},
               "statuses": ";".join(f"{k}={v}" for k, v in s["statuses"].items())}
        vals = [r["oracle_value"] for r in recs if "oracle_value" in r]
        if vals:
            row["oracle_value_mean"] = float(np.mean(vals))
        rows.append(row)
    return rows


def fmt_pm(mean, std, digits=0):
    return "n/a" if not np.isfinite(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def summary_markdown(rows) -> str:
    lines = ["| controller | flow | layout | episodes | success | thrust impulse (N s) | electrical (kJ) | steps |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {r['flow']} | {r['layout']} | {r['episodes']} | "
                     f"{100 * r['success']:.1f} % | {fmt_pm(r['thrust_impulse_mean'], r['thrust_impulse_std'])} | "
                     f"{fmt_pm(r['electrical_mean'] / 1e3, r['electrical_std'] / 1e3, 2)} | "
                     f"{r['steps_mean']:.0f} |")
    return "\n".join(lines) + "\n\nEnergies are over successful episodes only.\n"


def write_outputs(out: Path, records, timing, meta: dict) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    rows = group_summaries(records)
    (out / "records.json").write_text(json.dumps({"meta": meta, "timing": timing, "records": records}, indent=1))
    with open(out / "summary.csv", "w", newline="") as fh:
        keys = sorted({k for r in rows for k in r}, key=lambda k: list(rows[0]).index(k) if k in rows[0] else 99)
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    md = [f"# Evaluation ({meta['episodes']} episodes per job, seed {meta['seed']})", "", summary_markdown(rows)]
    if "astar_replan_ms_mean" in timing:
        md.append(f"A* replan: {timing['astar_replan_ms_mean']:.2f} ms mean, "
                  f"{timing['astar_replan_ms_p95']:.2f} ms p95 over {timing['astar_replans']} replans.\n")
    (out / "summary.md").write_text("\n".join(md))
    return rows


def main(argv=None) -> int:
    from khalasi_msgs_py.cli import CliParser, int_in

    from .layouts import LAYOUT_NAMES

    ap = CliParser(prog="python -m khalasi_policy.evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--controllers", nargs="+", default=["astar", "go_to_goal"],
                    help=f"names ({', '.join(POLICIES + BASELINES)}) or policy file paths")
    ap.add_argument("--flows", nargs="+", default=["single_cylinder"], help="flow names or NetCDF paths")
    ap.add_argument("--layouts", nargs="+", default=["vertical"], choices=LAYOUT_NAMES,
                    help="vertical, l_shaped, grid (10 x 10 spawn points, target (290, 50)) or random")
    ap.add_argument("--episodes", type=int_in(1), default=20)
    ap.add_argument("--seed", type=int_in(0), default=0)
    ap.add_argument("--first-episode", type=int_in(0), default=0,
                    help="evaluate episodes FIRST .. FIRST + episodes - 1 of the seed (held-out sets)")
    ap.add_argument("--workers", type=int, default=1,
                    help="worker processes (local), or the CPUs of a local Ray (default there: all)")
    ap.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="local process pool or Ray tasks (pip install -e '.[ray]')")
    ap.add_argument("--address", default=None,
                    help="with --backend ray: join this cluster (auto, HOST:PORT, ray://HOST:PORT)")
    ap.add_argument("--chunk", type=int, default=10,
                    help="episodes per worker task, stepped together (a chunk runs until its longest episode ends)")
    ap.add_argument("--trajectories", action="store_true", help="store every episode's trajectory")
    ap.add_argument("--ocean-native", action="store_true", help="keep NetCDF flows in their own SI scale")
    ap.add_argument("--out", type=Path, default=Path("results/eval"))
    ap.add_argument("--max-steps", type=int, default=None,
                    help="override the step limit (default 1500, the paper's; energies then differ from it)")
    ap.add_argument("--quick", action="store_true", help="2 episodes per job (a smoke test)")
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.workers < 1 or a.chunk < 1 or (a.max_steps is not None and a.max_steps < 1):
        ap.error("--episodes, --workers, --chunk and --max-steps must be >= 1")
    if a.first_episode < 0:
        ap.error("--first-episode must be >= 0")
    episodes = 2 if a.quick else a.episodes
    from khalasi_flow_sim import FlowError
    from .backends import BackendError, check_backend
    from .policy import PolicyLoadError
    arg = "--backend"
    try:   # fail early, in this process, on unknown names or bad files
        check_backend(a.backend, a.address)
        arg = "--controllers"
        for c in a.controllers:
            if c not in BASELINES:
                make_controller(c)
        arg = "--flows"
        for f in a.flows:
            load_flow(f, a.ocean_native)
    except (PolicyLoadError, FlowError, ValueError, BackendError) as e:
        allowed = {"--controllers": f"; allowed: {', '.join(POLICIES + BASELINES)} or a policy file",
                   }.get(arg, "")             # the flow loader's message lists the flows itself
        print(f"{ap.prog}: error: argument {arg}: {e}{allowed}", file=sys.stderr)
        return 2
    jobs = [(c, f, l) for c in a.controllers for f in a.flows for l in a.layouts]
    t0 = time.perf_counter()
    try:
        records, timing = run_jobs(jobs, episodes, a.seed, a.workers, a.chunk, a.trajectories, a.ocean_native,
                                   max_steps=a.max_steps, first_episode=a.first_episode, backend=a.backend,
                                   address=a.address)
    except BackendError as e:      # a cluster address that does not answer
        print(f"error: {e}", file=sys.stderr)
        return 2
    timing["wall_s"] = time.perf_counter() - t0
    meta = {"controllers": a.controllers, "flows": a.flows, "layouts": a.layouts, "episodes": episodes,
            "seed": a.seed, "first_episode": a.first_episode, "workers": a.workers, "backend": a.backend,
            "max_steps": a.max_steps or EnvConfig().max_steps}
    rows = write_outputs(a.out, records, timing, meta)
    print(summary_markdown(rows))
    print(f"wrote {a.out}/records.json, summary.csv, summary.md in {timing['wall_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
