"""Benchmark the full-knowledge baselines: A* replan time and the energy oracle's cost.

    .venv/bin/python benchmarks/baselines.py [--flow single_cylinder] [--replans 200] [--cell 5]
                                             [--episodes 2] [--oracle] [--oracle-cell 2.5] [--converge]
                                             [--max-seconds 600]

* Replan (target <= 10 ms on the project's 2-core machine): for ``--replans``
  random (vessel position, goal, time) triples, the time of each part of one
  replan on the graph of ``--cell`` m nodes: sampling the flow at the edge
  midpoints and nodes, the edge energies (four speed levels), and the search by
  A* (heapq, Euclidean heuristic) and by scipy's Dijkstra (same optimal cost,
  checked).  Then the per-step replan time the controller itself measures
  over ``--episodes`` vertical-layout episodes (flow sampling batched over the
  episodes).
* ``--oracle``: seconds and value of one dynamic programme at the default
  OracleConfig (cell ``--oracle-cell``) for a vertical-layout episode, with our Catmull-Rom sweep
  (``interpolation="bicubic"``, and ``"monotone"``) next to bilinear, each with its
  greedy relaxed rollout's cost, and the split update (``scheme="split"``)
  beside the direct one: speed ratio and value difference; ``--converge`` prints the refinement table
  of :func:`khalasi_policy.oracle.converge_oracle` (each level's cost
  capped by ``--max-seconds``).
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--flow", default="single_cylinder")
    ap.add_argument("--replans", type=int, default=200)
    ap.add_argument("--cell", type=float, default=5.0)
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--oracle", action="store_true")
    ap.add_argument("--converge", action="store_true")
    ap.add_argument("--oracle-cell", type=float, default=2.5, help="the --oracle comparison's cell (m)")
    ap.add_argument("--max-seconds", type=float, default=600.0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()

    import torch
    torch.set_num_threads(1)
    from khalasi_flow_sim import make_flow
    from khalasi_policy.oracle import OracleConfig, converge_oracle, oracle_value
    from khalasi_policy.planning import AStarConfig, AStarController, GridGraph, astar, shortest_path_csgraph
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluation import evaluate_controller

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} (shared machine: numbers depend on what else runs)")
    flow = make_flow(a.flow, **({"progress": False} if "cylinder" in a.flow else {}))
    g = GridGraph(flow.bounds, a.cell)
    print(f"graph: {g.nx} x {g.ny} nodes of {g.hx:g} x {g.hy:g} m, {g.n_edges} directed edges, "
          f"{len(g.sample_x)} flow samples per replan")
    speeds = AStarConfig().speeds
    rng = np.random.default_rng(a.seed)
    x0, x1, y0, y1 = flow.bounds
    parts = {"sample flow": [], "edge energies": [], "A* (heapq)": [], "Dijkstra (csgraph)": []}
    for _ in range(a.replans):
        t = rng.uniform(0.0, max(getattr(flow, "phase_period", 0.0) or 0.0, 100.0) + 700.0)
        s = rng.uniform([x0, y0], [x0 + 0.2 * (x1 - x0), y1])
        e = rng.uniform([x0 + 0.8 * (x1 - x0), y0], [x1, y1])
        t0 = time.perf_counter()
        u, v = flow.velocity(g.sample_x, g.sample_y, t)
        t1 = time.perf_counter()
        cost, _, wet = g.edge_costs(u, v, speeds)
        t2 = time.perf_counter()
        a_s, a_g = g.nearest_wet_node(s[0], s[1], wet), g.nearest_wet_node(e[0], e[1], wet)
        _, c1 = astar(g, cost, a_s, a_g)
        t3 = time.perf_counter()
        _, c2 = shortest_path_csgraph(g, cost, a_s, a_g)
        t4 = time.perf_counter()
        assert (not np.isfinite(c1) and not np.isfinite(c2)) or abs(c1 - c2) <= 1e-9 * max(c1, 1.0)
        for k, d in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            parts[k].append(1e3 * d)
    print(f"\nreplan parts over {a.replans} random replans (ms): mean / p95")
    for k, d in parts.items():
        print(f"  {k:20s} {np.mean(d):7.3f} / {np.percentile(d, 95):7.3f}")
    for name in ("A* (heapq)", "Dijkstra (csgraph)"):
        tot = np.array(parts["sample flow"]) + np.array(parts["edge energies"]) + np.array(parts[name])
        print(f"  total with {name:18s} {tot.mean():7.3f} / {np.percentile(tot, 95):7.3f}")

    for method in ("astar", "dijkstra"):
        ctl = AStarController(AStarConfig(cell=a.cell, method=method))
        t0 = time.perf_counter()
        recs = evaluate_controller(ctl, flow, "vertical", a.episodes, seed=a.seed)
        wall = time.perf_counter() - t0
        steps = sum(r["steps"] for r in recs)
        print(f"\nAStarController(method={method}) in {a.episodes} vertical episodes: {len(ctl.replan_ms)} replans, "
              f"{np.mean(ctl.replan_ms):.2f} ms mean, {np.percentile(ctl.replan_ms, 95):.2f} ms p95; "
              f"{steps} env steps in {wall:.1f} s; success {sum(r['success'] for r in recs)}/{len(recs)}")

    if a.oracle or a.converge:
        start, goal, t0_ep = (25.0, 30.0), (275.0, 60.0), 100.0
        horizon = EnvConfig().max_steps * EnvConfig().dt
        # our Catmull-Rom sweep (plain and clipped) next to bilinear interpolation on the same
        # discretisation, each with the cost of its greedy relaxed rollout (achieved: the minimum is below it),
        # and the split update beside the direct one (speed ratio and value difference side by side)
        direct = {}
        for interp, scheme in (("bicubic", "direct"), ("monotone", "direct"), ("monotone", "split"),
                               ("bilinear", "direct"), ("bilinear", "split")):
            cfg = OracleConfig(cell=a.oracle_cell, interpolation=interp, scheme=scheme)
            val, sol = oracle_value(flow, start, goal, t0_ep, horizon, cfg)
            roll = sol.relaxed_rollout(start)
            vs = ""
            if scheme == "direct":
                direct[interp] = (val, sol.seconds)
            else:
                dv, ds = direct[interp]
                vs = f"; against direct: {ds / sol.seconds:.2f}x the speed, value {100 * (val - dv) / dv:+.2f} %"
            print(f"\noracle, {cfg}: value {val:.1f} N s in {sol.seconds:.1f} s "
                  f"({sol.stats['interpolations'] / sol.seconds / 1e6:.1f} M interpolations/s); relaxed rollout "
                  f"{roll['cost']:.1f} N s, {'reached' if roll['reached'] else 'did not reach'}{vs}")
        if a.converge:
            rows, _ = converge_oracle(flow, start, goal, t0_ep, horizon, max_seconds=a.max_seconds, progress=True)
            print("\n| level | refined | cell (m) | step (s) | value (N s) | change | seconds |")
            print("|---:|---|---:|---:|---:|---:|---:|")
            for r in rows:
                print(f"| {r['level']} | {r['refined']} | {r['cell_m']:g} | {r['time_step_s']:g} | "
                      f"{r['value_Ns']:.1f} | {r['change']:.1%} | {r['seconds']:.1f} |")
            print("converged" if rows[-1]["converged"] else "not converged within the limits")


if __name__ == "__main__":
    main()
