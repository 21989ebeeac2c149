"""Benchmark the flows: cylinder cache builds (time, MLUPS) and point-sampling throughput.

    .venv/bin/python benchmarks/flow.py [--no-build] [--points 1000000] [--repeats 3]

* Cache build: each cylinder wake at the shipped defaults (CylinderFlowConfig())
  is built from scratch in a temporary $KHALASI_CACHE (spin-up + record +
  writing the .npz), so the number is what a fresh machine pays.  MLUPS =
  lattice node updates (nx * ny * lattice steps) / build time, so the
  recording and the probe are included; given per wall second and per CPU
  second of this process (the machine is shared, so wall time depends on
  what else runs).  Target: <= 30 s per cache on the
  project's 2-core machine.  ``--no-build`` skips this (~40 s of CPU) and
  samples the default caches instead.
* Sampling: ``flow.velocity(x, y, t)`` on ``--points`` random points inside the
  bounds at random times in one call (best of ``--repeats``), and the rate of
  single-point calls.  Target: >= 1e6 points/s.  Both ocean samples are
  included when ../shared/data/ocean (or $KHALASI_OCEAN_DATA) has them.
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def build_cylinders() -> tuple[list[dict], dict]:
    from khalasi_flow_sim.lbm import CylinderFlow, CylinderFlowConfig

    rows, flows = [], {}
    old = os.environ.get("KHALASI_CACHE")
    with tempfile.TemporaryDirectory(prefix="khalasi-bench-") as tmp:
        os.environ["KHALASI_CACHE"] = tmp
        try:
            for layout in ("single", "double", "oscillating"):
                cfg = CylinderFlowConfig(layout=layout)
                t0, c0 = time.perf_counter(), time.process_time()
                flow = CylinderFlow(cfg, progress=True)
                dt, cpu = time.perf_counter() - t0, time.process_time() - c0
                assert not flow.from_cache, "the benchmark must build, not load"
                n_steps = int(flow.info["spinup_steps"]) + cfg.record_control_steps * cfg.lattice_steps_per_control
                rows.append({"flow": f"{layout}_cylinder", "build_s": dt, "cpu_s": cpu, "lattice_steps": n_steps,
                             "mlups": cfg.nx * cfg.ny * n_steps / dt / 1e6,
                             "mlups_cpu": cfg.nx * cfg.ny * n_steps / cpu / 1e6,
                             "cache_mb": flow.cache_path.stat().st_size / 1e6})
                flows[f"{layout}_cylinder"] = flow
        finally:
            if old is None:
                os.environ.pop("KHALASI_CACHE", None)
            else:
                os.environ["KHALASI_CACHE"] = old
    return rows, flows


def sampling_rate(flow, n: int, repeats: int, seed: int = 0) -> tuple[float, float, float]:
    """(points/s for one call of n points, the same per CPU second, single-point calls/s)."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = flow.bounds
    x = rng.uniform(x0, x1, n)
    y = rng.uniform(y0, y1, n)
    t = rng.uniform(0.0, max(float(getattr(flow, "phase_period", 0.0) or 0.0), 100.0), n)
    flow.velocity(x[:1000], y[:1000], t[:1000])       # warm-up
    best = best_cpu = np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        flow.velocity(x, y, t)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    m = 2000
    t0 = time.perf_counter()
    for i in range(m):
        flow.velocity(x[i], y[i], t[i])
    single = m / (time.perf_counter() - t0)
    return n / best, n / best_cpu, single


def ocean_files() -> list[Path]:
    for d in (os.environ.get("KHALASI_OCEAN_DATA"), REPO.parent / "shared" / "data" / "ocean"):
        if d and Path(d).is_dir():
            files = sorted(Path(d).glob("*.nc"))
            if files:
                return files
    return []


def main(argv=None) -> int:
    from khalasi_flow_sim import make_flow

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-build", action="store_true", help="skip the cache builds; sample the default caches")
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"numpy {np.__version__}, load average {os.getloadavg()[0]:.2f}")
    builds, flows = ([], {}) if args.no_build else build_cylinders()
    for name in ("single_cylinder", "double_cylinder", "oscillating_cylinder", "double_gyre", "quad_gyre"):
        if name not in flows:
            flows[name] = make_flow(name, **({"progress": False} if "cylinder" in name else {}))
    for f in ocean_files():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            flows[f.name] = make_flow(str(f), refine=2, time_refine=2, rescale_to=(300.0, 0.8))
    if builds:
        print("\n| cylinder flow | cache build wall (s) | CPU (s) | lattice steps | MLUPS wall | MLUPS per CPU s "
              "| cache (MB) |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for r in builds:
            print(f"| {r['flow']} | {r['build_s']:.1f} | {r['cpu_s']:.1f} | {r['lattice_steps']} | {r['mlups']:.1f} | "
                  f"{r['mlups_cpu']:.1f} | {r['cache_mb']:.0f} |")
    print(f"\n| flow | points/s wall ({args.points:.0e} points, one call) | points per CPU s | "
          "single-point calls/s |")
    print("|---|---:|---:|---:|")
    for name, flow in flows.items():
        rate, rate_cpu, single = sampling_rate(flow, args.points, args.repeats)
        print(f"| {name} | {rate:.3g} | {rate_cpu:.3g} | {single:.3g} |")
    print(f"\nload average at the end {os.getloadavg()[0]:.2f} (wall numbers include other processes' share "
          "of the CPUs; CPU-second numbers are this process's own)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
