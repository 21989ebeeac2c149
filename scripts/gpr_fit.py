"""Fit the GPR hyperparameters by marginal likelihood on drifter windows.

Drifters released on the left of each cylinder wake sample the flow: every
50 steps, 55 points scattered over the 64 m box around the drifter (the
reconstruction grid) at that time form a window on which scikit-learn
maximises the log marginal likelihood of C(s^2) * RBF(l) + White(n^2) per
velocity component.  (Windows taken along the drifter's own path are nearly
one-dimensional and ~15 m long; fitted on them the prior collapses to the
along-track variation, s ~ 0.004 m/s, l ~ 4 m, which says nothing about the
field off the track that the map must extrapolate to.)  Prints the per-flow medians and the
overall median that khalasi_gpr ships as defaults.

    python scripts/gpr_fit.py [--flows single_cylinder ...] [--drifters 6]
"""
import argparse
import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from khalasi_flow_sim import make_flow


def drifter_windows(flow, n_drifters, rng, dt=0.5, steps=1200, t_limit=55, every=50):
    x0, x1, y0, y1 = flow.bounds
    for _ in range(n_drifters):
        p = np.array([x0 + 10.0, rng.uniform(y0 + 10, y1 - 10)])
        t0 = rng.uniform(0, getattr(flow, "phase_period", 0.0) or 1.0)
        for k in range(steps):
            u, v = flow.velocity(p[0], p[1], t0 + k * dt)
            if not np.isfinite(u) or not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
                break
            p = p + dt * np.array([float(u), float(v)])
            if k % every == 0:
                px = np.clip(p[0] + rng.uniform(-32, 32, t_limit), x0, x1)
                py = np.clip(p[1] + rng.uniform(-32, 32, t_limit), y0, y1)
                pu, pv = flow.velocity(px, py, t0 + k * dt)
                ok = np.isfinite(pu)
                yield np.stack([px[ok], py[ok], pu[ok], pv[ok]], -1)


def fit(window):
    out = []
    for c in (2, 3):
        y = window[:, c] - window[:, c].mean()
        kernel = ConstantKernel(0.01, (1e-6, 1.0)) * RBF(10.0, (1.0, 200.0)) + WhiteKernel(1e-4, (1e-8, 1e-1))
        gp = GaussianProcessRegressor(kernel, normalize_y=False, n_restarts_optimizer=1, random_state=0)
        gp.fit(window[:, :2], y)
        k = gp.kernel_
        out.append((k.k1.k2.length_scale, np.sqrt(k.k1.k1.constant_value), np.sqrt(k.k2.noise_level)))
    return np.array(out)  # (2 components, [l, s, n])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flows", nargs="+", default=["single_cylinder", "double_cylinder", "oscillating_cylinder"])
    ap.add_argument("--drifters", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    warnings.filterwarnings("ignore", category=ConvergenceWarning)
    rng = np.random.default_rng(args.seed)
    allfits = []
    for name in args.flows:
        flow = make_flow(name)
        fits = np.array([fit(w) for w in drifter_windows(flow, args.drifters, rng)])
        allfits.append(fits)
        med = np.median(fits, axis=0)
        print(f"{name:22s} windows={len(fits):3d}  vx: l={med[0,0]:.2f} s={med[0,1]:.3f} n={med[0,2]:.4f}"
              f"   vy: l={med[1,0]:.2f} s={med[1,1]:.3f} n={med[1,2]:.4f}")
    med = np.median(np.concatenate(allfits), axis=0)
    print(f"{'all (shipped default)':22s}              vx: l={med[0,0]:.2f} s={med[0,1]:.3f} n={med[0,2]:.4f}"
          f"   vy: l={med[1,0]:.2f} s={med[1,1]:.3f} n={med[1,2]:.4f}")


if __name__ == "__main__":
    main()
