"""Benchmark the oracle's split-sweep kernels against their plain versions, side by side.

    .venv/bin/python benchmarks/oracle_kernels.py [--flow oscillating_cylinder] [--cell 0.15625] [--repeats 3]

At one cell of the DP grid, prints best-of-``--repeats`` seconds, the ratio
and whether the results agree, for the three kernels that dominate a step of
``OracleConfig(scheme="split")`` (see ``solve_oracle``):

* the flow at every node: ``flow.velocity`` on the meshgrid against
  ``GriddedFlow.velocity_on_grid`` (separable; must be bit-identical);
* the band's Catmull-Rom reads (one per node and action at ~5 % of the nodes,
  clustered like the band's arrival points): one whole-array pass against
  chunks of points (``catmull_rom(chunk=...)``; bit-identical);
* the split step away from the band (the stencil ``G`` and its read at the
  drifted nodes): the torch passes it was (one pass per tap, action and clamp)
  against the fused numba kernel ``khalasi_policy.oracle.kernels.stencil_min`` +
  ``read_shifted`` (float32 like the torch passes, so not bit-identical: the
  largest difference relative to the largest value is printed);
* the direct update at the band's nodes (the direct scheme's step at every
  node): ``catmull_rom`` gathers in blocks against ``direct_update`` (difference printed likewise).

Wall seconds on a shared machine: the load average is printed with them.
"""
from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np
import torch


def best_of(fn, repeats: int):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def torch_split_step(sweep, V, wu, wv, tau):
    """The split step as the torch passes before the numba kernels: one pass per tap, action and clamp."""
    from khalasi_policy.oracle.interpolation import catmull_rom, with_ghost_nodes
    ny, nx, P = sweep.ny, sweep.nx, sweep.reach
    pad = torch.nn.functional.pad(with_ghost_nodes(V), (P - 1,) * 4)
    G = torch.full((ny, nx), float("inf"))
    for a in range(len(sweep.cost)):
        i0, j0 = int(sweep.i0[a]), int(sweep.j0[a])
        t = torch.zeros((ny + 2 * P, nx))
        for o in range(4):
            if sweep.wx[a, o]:
                c = P + i0 + o - 1
                t.add_(pad[:, c:c + nx], alpha=float(sweep.wx[a, o]))
        val = torch.zeros((ny, nx))
        for o in range(4):
            if sweep.wy[a, o]:
                r = P + j0 + o - 1
                val.add_(t[r:r + ny], alpha=float(sweep.wy[a, o]))
        cell = [pad[P + j0 + b:P + j0 + b + ny, P + i0 + k:P + i0 + k + nx] for b in (0, 1) for k in (0, 1)]
        lo = torch.minimum(torch.minimum(cell[0], cell[1]), torch.minimum(cell[2], cell[3]))
        hi = torch.maximum(torch.maximum(cell[0], cell[1]), torch.maximum(cell[2], cell[3]))
        torch.minimum(G, torch.minimum(torch.maximum(val, lo), hi).clamp_(min=0.0).add_(float(sweep.cost[a])), out=G)
    # node indices in float64: the torch step had them in float32, whose rounding (3e-5 of a node at index
    # 1000) can move a monotone read into the next cell (measured: 0.65 on a uniform(0, 100) grid)
    fi = torch.as_tensor(np.arange(nx)[None, :] + wu.reshape(ny, nx) * tau / sweep.hx, dtype=torch.float64)
    fj = torch.as_tensor(np.arange(ny)[:, None] + wv.reshape(ny, nx) * tau / sweep.hy, dtype=torch.float64)
    return catmull_rom(G.double(), fi.reshape(-1), fj.reshape(-1), True).clamp(min=0.0).float()


def torch_direct(V, nodes, wu, wv, tau, xs, ys, ux, uy, cost, goal, radius, penalty, block: int = 4096):
    """The direct update at ``nodes`` by ``catmull_rom`` gathers, in blocks, with the ball and bounds fixes."""
    from khalasi_policy.oracle.interpolation import catmull_rom, with_ghost_nodes
    ghost = with_ghost_nodes(V).double()
    hx, hy = xs[1] - xs[0], ys[1] - ys[0]
    out = torch.empty(len(nodes))
    for s in range(0, len(nodes), block):
        n = nodes[s:s + block]
        px = xs[n % len(xs), None] + (ux[None] + wu[s:s + block, None]) * tau
        py = ys[n // len(xs), None] + (uy[None] + wv[s:s + block, None]) * tau
        val = catmull_rom(V, torch.as_tensor((px - xs[0]) / hx), torch.as_tensor((py - ys[0]) / hy), True,
                           padded=ghost).numpy()
        d = np.hypot(px - goal[0], py - goal[1])
        outside = (px < xs[0]) | (px > xs[-1]) | (py < ys[0]) | (py > ys[-1])
        val = np.where(outside, penalty * np.maximum(d - radius, 0.0), np.maximum(val, 0.0))
        val = np.where(d < radius, 0.0, val)
        out[s:s + block] = torch.as_tensor((cost[None] + val).min(axis=1), dtype=torch.float32)
    return out


def main(argv=None) -> int:
    from khalasi_policy.oracle import OracleConfig
    from khalasi_policy.oracle.config import actions
    from khalasi_policy.oracle.interpolation import catmull_rom
    from khalasi_policy.oracle.split import SplitSweep, direct_update
    from khalasi_thrusters import VesselParams
    from khalasi_policy.evaluate import load_flow

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flow", default="oscillating_cylinder")
    ap.add_argument("--cell", type=float, default=0.15625, help="DP cell (m)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=os.cpu_count(), help="numba threads (default: every core)")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)                               # as scripts/converge_oracle.py runs a solve
    numba.set_num_threads(a.threads)
    flow = load_flow(a.flow)
    x0, x1, y0, y1 = flow.bounds
    xs = np.linspace(x0, x1, int(round((x1 - x0) / a.cell)) + 1)
    ys = np.linspace(y0, y1, int(round((y1 - y0) / a.cell)) + 1)
    t = 0.5 * float(getattr(flow, "phase_period", 0.0) or 0.0)
    print(f"{a.flow}, cell {a.cell:g} m: {len(xs)} x {len(ys)} = {xs.size * ys.size} nodes; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, torch threads 1, numba threads {a.threads}")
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
    ux, uy = actions(cfg.headings, cfg.speeds, VesselParams())
    ci = rng.uniform(0, len(xs) - 1, n_nodes)[:, None] + ux[None] * cfg.time_step / a.cell
    cj = rng.uniform(0, len(ys) - 1, n_nodes)[:, None] + uy[None] * cfg.time_step / a.cell
    fi = torch.as_tensor(ci.ravel(), dtype=torch.float32)
    fj = torch.as_tensor(cj.ravel(), dtype=torch.float32)
    s_whole, r_whole = best_of(lambda: catmull_rom(V, fi, fj, True, chunk=fi.numel()), a.repeats)
    s_chunk, r_chunk = best_of(lambda: catmull_rom(V, fi, fj, True), a.repeats)
    rows.append((f"Catmull-Rom, {fi.numel():.1e} reads", "one pass", s_whole, "chunked", s_chunk,
                 "bit-identical" if torch.equal(r_whole, r_chunk) else "DIFFERENT"))

    cost = VesselParams().surge_damping * np.hypot(ux, uy) * cfg.time_step
    goal = np.array([x1 - 10.0, 0.5 * (y0 + y1)])
    pen = cfg.shortfall_penalty * VesselParams().surge_damping
    sweep = SplitSweep(xs, ys, ux, uy, cost, cfg.time_step, goal, 5.0, "monotone")
    wu = np.nan_to_num(gu).ravel()
    wv = np.nan_to_num(gv).ravel()
    sweep.step(V, wu, wv, cfg.time_step)                # compile (numba caches it on disk after the first run)
    s_torch, g_torch = best_of(lambda: torch_split_step(sweep, V, wu, wv, cfg.time_step), a.repeats)
    s_numba, g_numba = best_of(lambda: sweep.step(V, wu, wv, cfg.time_step), a.repeats)
    band = sweep.band(np.zeros(xs.size * ys.size, dtype=bool), wu, wv, cfg.time_step).numpy()
    inside = np.ones(xs.size * ys.size, dtype=bool)
    inside[band] = False
    diff = float((g_torch - g_numba).abs().numpy()[inside].max() / g_torch.abs().max())
    rows.append(("G stencil + read, one step", "torch passes", s_torch, f"numba, {numba.get_num_threads()} threads",
                 s_numba, f"max diff {diff:.1e} of max V"))

    def direct(nodes):
        return direct_update(V, nodes, wu[nodes], wv[nodes], cfg.time_step, xs, ys, ux, uy, cost, goal, 5.0, pen,
                              "monotone")
    direct(band[:8])
    s_torch, d_torch = best_of(lambda: torch_direct(V, band, wu[band], wv[band], cfg.time_step, xs, ys, ux, uy, cost,
                                                    goal, 5.0, pen), a.repeats)
    s_numba, d_numba = best_of(lambda: direct(band), a.repeats)
    diff = float((d_torch - d_numba).abs().max() / d_torch.abs().max())
    rows.append((f"direct update at the band ({len(band)} nodes)", "catmull_rom gathers", s_torch,
                 f"numba, {numba.get_num_threads()} threads", s_numba, f"max diff {diff:.1e} of max"))

    print("\n| kernel | plain | s | ours | s | plain / ours | results |")
    print("|---|---|---:|---|---:|---:|---|")
    for name, pn, ps, on, os_, res in rows:
        print(f"| {name} | {pn} | {ps:.3f} | {on} | {os_:.3f} | {ps / os_:.1f}x | {res} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
