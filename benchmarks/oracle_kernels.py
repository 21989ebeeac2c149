"""Benchmark the oracle's split-sweep kernels against their plain versions, side by side.

    .venv/bin/python benchmarks/oracle_kernels.py [--flow oscillating_cylinder] [--cell 0.15625] [--repeats 3]

At one cell of the DP grid, prints best-of-``--repeats`` seconds, the ratio
and whether the results agree, for the three kernels that dominate a step of
``OracleConfig(scheme="split")`` (see ``solve_oracle``):

* the flow at every node: ``flow.velocity`` on the meshgrid against
  ``GriddedFlow.velocity_on_grid`` (separable; must be bit-identical);
* the band's Catmull-Rom reads (one per node and action at ~5 % of the nodes,
  clustered like the band's arrival points): one whole-array pass against
  chunks of points (``_catmull_rom(chunk=...)``; bit-identical);
* the stencil ``G`` of one step: one strip of the whole grid against the
  default ``_SplitSweep.strip_rows`` (bit-identical).

Wall seconds on a shared machine: the load average is printed with them.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch


def best_of(fn, repeats: int):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    from khalasi_policy.baselines import OracleConfig, VesselParams, _actions, _catmull_rom, _SplitSweep
    from khalasi_policy.evaluate import load_flow

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flow", default="oscillating_cylinder")
    ap.add_argument("--cell", type=float, default=0.15625, help="DP cell (m)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)                               # as scripts/converge_oracle.py runs a solve
    flow = load_flow(a.flow)
    x0, x1, y0, y1 = flow.bounds
    xs = np.linspace(x0, x1, int(round((x1 - x0) / a.cell)) + 1)
    ys = np.linspace(y0, y1, int(round((y1 - y0) / a.cell)) + 1)
    t = 0.5 * float(getattr(flow, "phase_period", 0.0) or 0.0)
    print(f"{a.flow}, cell {a.cell:g} m: {len(xs)} x {len(ys)} = {xs.size * ys.size} nodes; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, torch threads 1")
    rows = []

    X, Y = np.meshgrid(xs, ys)
    s_plain, (pu, pv) = best_of(lambda: flow.velocity(X, Y, t), a.repeats)
    s_grid, (gu, gv) = best_of(lambda: flow.velocity_on_grid(xs, ys, t), a.repeats)
    same = np.array_equal(pu, gu, equal_nan=True) and np.array_equal(pv, gv, equal_nan=True)
    rows.append(("flow at the nodes", "velocity(meshgrid)", s_plain, "velocity_on_grid", s_grid,
                 "bit-identical" if same else "DIFFERENT"))

    rng = np.random.default_rng(a.seed)
    V = torch.as_tensor(rng.uniform(0.0, 100.0, (len(ys), len(xs))), dtype=torch.float32)
    n_nodes = max(1, int(0.05 * xs.size * ys.size))
    cfg = OracleConfig(cell=a.cell, interpolation="monotone", scheme="split")
    ux, uy = _actions(cfg.headings, cfg.speeds, VesselParams())
    ci = rng.uniform(0, len(xs) - 1, n_nodes)[:, None] + ux[None] * cfg.time_step / a.cell
    cj = rng.uniform(0, len(ys) - 1, n_nodes)[:, None] + uy[None] * cfg.time_step / a.cell
    fi = torch.as_tensor(ci.ravel(), dtype=torch.float32)
    fj = torch.as_tensor(cj.ravel(), dtype=torch.float32)
    s_whole, r_whole = best_of(lambda: _catmull_rom(V, fi, fj, True, chunk=fi.numel()), a.repeats)
    s_chunk, r_chunk = best_of(lambda: _catmull_rom(V, fi, fj, True), a.repeats)
    rows.append((f"Catmull-Rom, {fi.numel():.1e} reads", "one pass", s_whole, "chunked", s_chunk,
                 "bit-identical" if torch.equal(r_whole, r_chunk) else "DIFFERENT"))

    sweep = _SplitSweep(xs, ys, ux, uy, VesselParams().surge_damping * np.hypot(ux, uy) * cfg.time_step,
                        cfg.time_step, np.array([x1 - 10.0, 0.5 * (y0 + y1)]), 5.0, "monotone")
    wu = np.nan_to_num(gu).ravel()
    wv = np.nan_to_num(gv).ravel()
    default_rows = sweep.strip_rows
    sweep.strip_rows = len(ys)
    s_one, g_one = best_of(lambda: sweep.step(V, wu, wv, cfg.time_step), a.repeats)
    sweep.strip_rows = default_rows
    s_strip, g_strip = best_of(lambda: sweep.step(V, wu, wv, cfg.time_step), a.repeats)
    rows.append(("G stencil + read, one step", "one strip", s_one, f"{default_rows}-row strips", s_strip,
                 "bit-identical" if torch.equal(g_one, g_strip) else "DIFFERENT"))

    print("\n| kernel | plain | s | ours | s | plain / ours | results |")
    print("|---|---|---:|---|---:|---:|---|")
    for name, pn, ps, on, os_, res in rows:
        print(f"| {name} | {pn} | {ps:.3f} | {on} | {os_:.3f} | {ps / os_:.1f}x | {res} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
