"""Measure the physics numbers the README quotes for the shipped flows.

    .venv/bin/python scripts/flow_physics.py [--osc-record 5000] [--seed 0]

* Strouhal number of each cylinder wake at the shipped defaults, from the
  cached probe signal (transverse velocity 2 D behind the first cylinder):
  mean period between upward zero crossings (linearly interpolated), checked
  against the peak of a zero-padded Hann-windowed FFT.
* Oscillating cylinder: dominant probe frequencies relative to the forcing
  frequency, the share of probe energy at forcing harmonics and the
  correlation between successive forcing periods, on a longer record
  (``--osc-record`` control steps, not cached; 0 skips it) - locked-in
  shedding would be periodic with the forcing (share ~1, correlation ~1).
* Passive drifter crossing time in each wake: a massless particle advected
  (midpoint rule, control_dt) from x = 10 m at several y and seeded start
  phases until it reaches x = W; reported in control steps.
* The wake's shelter: the mean streamwise current and the spread of the flow's
  direction by lateral position, behind the cylinders (x 90-280 m, t 0-600 s).
  A boat stemming the current at full way on pays c_s u / (u - c) per metre
  over ground, so the slower water of the wake's centreline is where a route
  upstream is cheapest, and the direction's spread is what a boat that senses
  only the current at its position sees of the wake's axis (docs/energy_target.md).

Uses (and if needed builds) the default caches under $KHALASI_CACHE.
"""
from __future__ import annotations

import argparse

import numpy as np


def zero_crossing_period(x: np.ndarray, dt: float) -> tuple[float, float, int]:
    """(mean period, std of the periods, number of periods) from upward zero crossings."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    s = np.signbit(x)
    i = np.where(s[:-1] & ~s[1:])[0]
    tc = (i - x[i] / (x[i + 1] - x[i])) * dt
    per = np.diff(tc)
    return float(per.mean()), float(per.std()), len(per)


def fft_peak_frequency(x: np.ndarray, dt: float, pad: int = 2 ** 20) -> float:
    """Peak frequency of a Hann-windowed, zero-padded spectrum, refined by a parabola on log|X|."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    X = np.abs(np.fft.rfft(x * np.hanning(len(x)), max(pad, len(x))))
    k = int(np.argmax(X[1:-1])) + 1
    a, b, c = np.log(X[k - 1:k + 2] + 1e-300)
    off = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    return float((k + off) / (len(X) - 1) * 0.5 / dt)


def spectral_peaks(x: np.ndarray, dt: float, n: int = 6, rel: float = 0.1):
    from scipy.signal import find_peaks

    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    N = 2 ** 21
    X = np.abs(np.fft.rfft(x * np.hanning(len(x)), N))
    fr = np.fft.rfftfreq(N, dt)
    pk, _ = find_peaks(X, height=rel * X.max())
    pk = pk[np.argsort(X[pk])[::-1]][:n]
    return [(float(fr[k]), float(X[k] / X.max())) for k in pk]


def periodicity(x: np.ndarray, samples_per_period: int) -> tuple[float, list[float]]:
    """(share of energy at harmonics of the period, correlations of successive periods)."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    m = len(x) // samples_per_period
    seg = x[:m * samples_per_period]
    E = np.abs(np.fft.rfft(seg)) ** 2
    share = float(E[::m].sum() / E.sum())
    cyc = seg.reshape(m, samples_per_period)
    corr = [float(np.corrcoef(cyc[i], cyc[i + 1])[0, 1]) for i in range(m - 1)]
    return share, corr


def drift_steps(flow, x0: float, y0: float, t0: float, dt: float, max_steps: int) -> int | None:
    """Control steps for a passive drifter from (x0, y0) at t0 to reach x_max; None if it does not."""
    x_max = flow.bounds[1]
    x, y, t = x0, y0, t0
    for n in range(1, max_steps + 1):
        u, v = flow.velocity(x, y, t)
        xm, ym = x + 0.5 * dt * float(u), y + 0.5 * dt * float(v)
        if xm >= x_max:  # leaves through the outflow within this step
            return n
        um, vm = flow.velocity(xm, ym, t + 0.5 * dt)
        x, y, t = x + dt * float(um), y + dt * float(vm), t + dt
        if not (np.isfinite(x) and np.isfinite(y)):
            return None
        if x >= x_max:
            return n
    return None


#: where and when wake_profile samples: behind the cylinders, over more than one shedding period
SHELTER_XS = np.linspace(90.0, 280.0, 20)
SHELTER_TS = np.linspace(0.0, 600.0, 13)


def wake_profile(flow, ys, xs=SHELTER_XS, ts=SHELTER_TS):
    """Per lateral position y: (mean streamwise current u, m/s; std of the flow's direction, degrees) over the
    points ``xs`` and times ``ts`` (the direction unwrapped about the mean current's, so a wake that turns the
    flow back and forth reads its spread, not a wrap at +-180)."""
    out = []
    for y in ys:
        u, v = (np.array(a, dtype=float) for a in zip(*(flow.velocity(xs, np.full_like(xs, float(y)), float(t))
                                                         for t in ts)))
        mean_dir = np.arctan2(np.nanmean(v), np.nanmean(u))
        turn = np.angle(np.exp(1j * (np.arctan2(v, u) - mean_dir)))
        out.append((float(np.nanmean(u)), float(np.degrees(np.nanstd(turn)))))
    return out


def main(argv=None) -> int:
    from khalasi_flow_sim import make_flow
    from khalasi_flow_sim.lbm import CylinderFlowConfig, simulate

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--osc-record", type=int, default=5000, help="control steps of the long oscillating record")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--phases", type=int, default=4, help="start phases per start point")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print("## Strouhal numbers (shipped defaults)")
    for name in ("single_cylinder", "double_cylinder", "oscillating_cylinder"):
        flow = make_flow(name)
        cfg = flow.cfg
        p, sd, n = zero_crossing_period(flow.info["probe"], flow.info["probe_dt"])
        f_fft = fft_peak_frequency(flow.info["probe"], flow.info["probe_dt"])
        st = cfg.diameter / (p * cfg.inflow_speed)
        if cfg.layout == "oscillating":
            print(f"{name:22s} not periodic at one frequency (see the lock-in section); peak speed "
                  f"{flow.peak_speed:.3f} m/s; mass band {np.ptp(flow.info['mass']) / np.mean(flow.info['mass']):.2e} "
                  "(moving solid nodes)")
            continue
        print(f"{name:22s} Re {cfg.reynolds:g}  D {cfg.diameter:g} m  U {cfg.inflow_speed:g} m/s  blockage "
              f"{cfg.diameter / cfg.height:.2f}: period {p:.2f} s (+-{sd:.2f}, {n} periods) = "
              f"{p / cfg.control_dt:.1f} control steps, St {st:.4f} (zero crossings), "
              f"{f_fft * cfg.diameter / cfg.inflow_speed:.4f} (FFT); peak speed {flow.peak_speed:.3f} m/s; "
              f"mass band {np.ptp(flow.info['mass']) / np.mean(flow.info['mass']):.2e}")
    if args.osc_record > 0:
        cfg = CylinderFlowConfig(layout="oscillating", record_control_steps=args.osc_record,
                                 record_every=args.osc_record)
        _, _, info = simulate(cfg, progress=True)
        dt = info["probe_dt"]
        f_force = 1.0 / (cfg.osc_period_steps * cfg.control_dt)
        f_nat = None
        single = make_flow("single_cylinder")
        p, _, _ = zero_crossing_period(single.info["probe"], single.info["probe_dt"])
        f_nat = 1.0 / p
        spp = int(round(cfg.osc_period_steps * cfg.control_dt / dt))
        share, corr = periodicity(info["probe"], spp)
        print(f"\n## Oscillating cylinder lock-in ({args.osc_record} control steps = "
              f"{args.osc_record / cfg.osc_period_steps:.0f} forcing periods)")
        print(f"forcing f = {f_force:.5f} Hz (500 steps); natural shedding f0 = {f_nat:.5f} Hz "
              f"(f_force / f0 = {f_force / f_nat:.3f})")
        for f, r in spectral_peaks(info["probe"], dt):
            print(f"  peak {f:.5f} Hz = {f / f_force:.3f} f_force = {f / f_nat:.3f} f0, relative amplitude {r:.2f}")
        print(f"share of probe energy at forcing harmonics {share:.3f}; correlation of successive forcing "
              f"periods {min(corr):.2f}-{max(corr):.2f} (mean {np.mean(corr):.2f})")
    print("\n## Passive drifter crossing (x = 10 m to x = W, control_dt 0.5 s)")
    ys = (10.0, 20.0, 30.0, 40.0, 45.0, 55.0, 60.0, 70.0, 80.0, 90.0)
    for name in ("single_cylinder", "double_cylinder", "oscillating_cylinder"):
        flow = make_flow(name)
        dt = flow.cfg.control_dt
        steps, stuck = [], 0
        for y0 in ys:
            for t0 in rng.uniform(0.0, max(flow.phase_period, dt), args.phases):
                n = drift_steps(flow, 10.0, y0, float(t0), dt, 4000)
                if n is None:
                    stuck += 1
                else:
                    steps.append(n)
        s = np.array(steps)
        print(f"{name:22s} {len(s)} drifters: mean {s.mean():.0f} steps, median {np.median(s):.0f}, "
              f"min {s.min()}, max {s.max()}; {stuck} did not cross (hit the cylinder or left)")
    print("\n## The wake's shelter (x 90-280 m, t 0-600 s): mean streamwise current u, m/s / spread of the "
          "flow's direction, degrees, by y")
    ys = (20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0)
    print("| flow | " + " | ".join(f"y = {y:g} m" for y in ys) + " |")
    print("|---|" + "---:|" * len(ys))
    for name in ("single_cylinder", "double_cylinder", "oscillating_cylinder"):
        prof = wake_profile(make_flow(name), ys)
        print(f"| {name} | " + " | ".join(f"{u:.2f} / {d:.0f}" for u, d in prof) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
