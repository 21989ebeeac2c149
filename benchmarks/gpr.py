"""GPR update time: khalasi_gpr vs scikit-learn on the same windows (issue 4, target <= 2 ms).

One *update* is what the env and the node do per control step: add one sample
to every window, then predict mean and std (2, N, N) around each window's
agent.  For B windows batched in one ``BatchedFlowReconstructor`` the time is
reported per window (batched call time / B).  scikit-learn's time is
``GaussianProcessRegressor(C(s^2) * RBF(l), alpha=n^2, optimizer=None)``
``fit`` + ``predict(return_std=True)`` on the grid, for both components, per
window, on the same inputs (``--sklearn-windows`` of the B windows, cycling);
the ratio is sklearn / ours.  The largest difference between the two maps is printed as a check.

BLAS (and OpenMP) threads are pinned to 1 with threadpoolctl for both, so the
numbers are single-core.  Each entry is the median of ``--repeats`` timed
updates (best in brackets); on a shared machine the best is the closer
estimate of an idle core.

    python benchmarks/gpr.py [--repeats 15] [--t-limit 55] [--sizes 64 16] [--batches 1 16 64]
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as C
from threadpoolctl import threadpool_info, threadpool_limits
from tqdm import tqdm

from khalasi_gpr import BatchedFlowReconstructor, GPRConfig


def drifter_windows(B: int, n: int, rng: np.random.Generator):
    """B wiggly tracks of n samples 0.5 s apart (~0.5 m/s) with a smooth synthetic current."""
    k = np.arange(n)
    heading = rng.uniform(-np.pi, np.pi, B)[:, None] + 0.3 * np.sin(k[None, :] / rng.uniform(5, 15, (B, 1)))
    x = np.cumsum(0.25 * np.cos(heading), axis=1) + rng.uniform(-100, 100, (B, 1))
    y = np.cumsum(0.25 * np.sin(heading), axis=1) + rng.uniform(-100, 100, (B, 1))
    u = 0.1 * np.sin(x / 12.0) * np.cos(y / 15.0) + 0.05
    v = 0.08 * np.cos(x / 9.0 + y / 20.0)
    return x, y, np.broadcast_to(0.5 * k, (B, n)), u, v


def time_ours(cfg: GPRConfig, B: int, repeats: int, rng):
    x, y, t, u, v = drifter_windows(B, cfg.t_limit + repeats + 1, rng)
    rec = BatchedFlowReconstructor(B, cfg)
    for k in range(cfg.t_limit):
        rec.add(x[:, k], y[:, k], t[:, k], u[:, k], v[:, k])
    cpu, wall = [], []
    for k in range(cfg.t_limit, cfg.t_limit + repeats + 1):
        c0, w0 = time.thread_time(), time.perf_counter()
        rec.add(x[:, k], y[:, k], t[:, k], u[:, k], v[:, k])
        mean, std = rec.predict(x[:, k], y[:, k])
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
    scale = 1e3 / B
    return np.array(cpu[1:]) * scale, np.array(wall[1:]) * scale, rec, (x[:, k], y[:, k]), (mean, std)


def time_sklearn(rec: BatchedFlowReconstructor, centres, ours, n_windows: int):
    """Per-window fit + predict(return_std) for both components; max |diff| to ours."""
    cpu, wall, diff = [], [], 0.0
    order = [b % rec.n for b in range(n_windows)]         # cycles through the windows when B is small
    for i, b in enumerate([0] + order):                    # window 0 first as a warm-up
        pos, val, _ = rec.window(b)
        xs, ys = rec.grid_coordinates(centres[0][b], centres[1][b])
        gx, gy = np.meshgrid(xs, ys)
        query = np.stack([gx.ravel(), gy.ravel()], -1)
        c0, w0 = time.thread_time(), time.perf_counter()
        out = []
        for c in range(2):
            gp = GaussianProcessRegressor(C(rec.signal_std[c] ** 2) * RBF(rec.length_scale[c]),
                                          alpha=rec.noise_std[c] ** 2, optimizer=None)
            prior = val[:, c].mean()
            gp.fit(pos, val[:, c] - prior)
            m, s = gp.predict(query, return_std=True)
            out.append((m + prior, s))
        if i == 0:
            continue
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
        for c, (m, s) in enumerate(out):
            diff = max(diff, np.abs(m.reshape(gx.shape) - ours[0][b, c]).max(),
                       np.abs(s.reshape(gx.shape) - ours[1][b, c]).max())
    return np.array(cpu) * 1e3, np.array(wall) * 1e3, diff


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--sklearn-windows", type=int, default=4,
                    help="sklearn fits timed per row (cycling through the B windows)")
    ap.add_argument("--t-limit", type=int, default=GPRConfig.t_limit)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 16])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)

    rows = []
    with threadpool_limits(limits=1):
        pools = ", ".join(f"{p['internal_api']}={p['num_threads']}" for p in threadpool_info())
        jobs = [(N, B) for N in args.sizes for B in args.batches]
        for N, B in tqdm(jobs, desc="gpr benchmark"):
            cfg = GPRConfig(t_limit=args.t_limit, grid_size=N)
            ours, ours_wall, rec, centres, maps = time_ours(cfg, B, args.repeats, rng)
            sk, sk_wall, diff = time_sklearn(rec, centres, maps, args.sklearn_windows)
            rows.append((N, B, ours, sk, ours_wall, sk_wall, diff))

    load = os.getloadavg()
    print(f"\nkhalasi_gpr update (add + mean & std on N x N, both components), t_limit={args.t_limit}, "
          f"extent={GPRConfig.extent:g} m")
    print(f"threads pinned to 1 ({pools}); {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print("ms per window and update: CPU time of the (single) working thread, median [best] of the repeats; "
          "wall-clock medians on the right\n")
    print("| grid | windows B | khalasi_gpr CPU ms | scikit-learn CPU ms | sklearn / ours | khalasi_gpr wall ms "
          "| scikit-learn wall ms | max diff (m/s) |")
    print("|---|---|---|---|---|---|---|---|")
    for N, B, ours, sk, ow, sw, diff in rows:
        print(f"| {N}x{N} | {B} | {np.median(ours):.2f} [{ours.min():.2f}] | {np.median(sk):.1f} [{sk.min():.1f}] "
              f"| {np.median(sk) / np.median(ours):.1f}x | {np.median(ow):.2f} | {np.median(sw):.1f} | {diff:.1e} |")
    target = [np.median(r[2]) for r in rows if r[0] == 64]
    if target:
        print(f"\ntarget <= 2 ms per update at 64x64 on one core: worst median CPU time {max(target):.2f} ms -> "
              f"{'met' if max(target) <= 2.0 else 'NOT met'}")

if __name__ == "__main__":
    main()
