"""Reconstruction study (paper Fig. 2 and 3): how well the GPR map matches the true flow.

In each cylinder wake, drifters are released at x = 10 m at several y and at
two start phases and follow the current (explicit Euler at control_dt = 0.5 s,
the vessel model's zero-thrust step), sampling the exact flow at each step.
Every ``--every`` steps from step 150 on (so every window is full), the
window of the last ``t_limit`` samples is reconstructed on the 64 x 64 grid
centred on the drifter and compared with the true field at that time:

    MAE = mean over the valid cells and both components of |mean - true|  (m/s)

Valid cells: inside the flow's bounds and in water (the true field is finite).
Each evaluation counts once; the table gives the mean over all evaluations of
a flow (and, in brackets, the spread over drifters as the std of the
per-drifter means).  The constant predictor "window mean everywhere" (the GP's
prior mean) is the baseline.  Sweeps:

* t_limit in {5, 10, 20, 35, 55, 75, 100, 150} at extent 64 m (Fig. 2);
* extent in {32, 64, 128} m at t_limit 55;
* the shipped length scale times {0.5, 1, 2} at t_limit 55, extent 64 m.

Writes into ``--out`` (default docs/figures): ``gpr_mae_vs_tlimit.png``,
``gpr_reconstruction_<flow>.png`` (truth vs reconstruction at steps t, t+10,
t+20, Fig. 3), ``gpr_study.md`` (tables) and ``gpr_study.json`` (numbers).

    python scripts/gpr_study.py [--flows single_cylinder ...] [--every 20] [--out docs/figures]
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from khalasi_flow_sim import make_flow
from khalasi_gpr import BatchedFlowReconstructor, FlowReconstructor, GPRConfig

T_LIMITS = (5, 10, 20, 35, 55, 75, 100, 150)
EXTENTS = (32.0, 64.0, 128.0)
LENGTH_FACTORS = (0.5, 1.0, 2.0)
FLOWS = ("single_cylinder", "double_cylinder", "oscillating_cylinder")
RELEASE_Y = (15.0, 30.0, 42.0, 58.0, 70.0, 85.0)
START_TIMES = (0.0, 125.0)
FIRST_EVAL = 150
DT = 0.5


def drift(flow, x0: float, y0, t0, max_steps: int):
    """Drifter tracks released at (x0, y0[i]) at t0[i]: per drifter (x, y, t, u, v) arrays, cut
    where it leaves the bounds or the water (or at ``max_steps[i]``)."""
    bx0, bx1, by0, by1 = flow.bounds
    y0, t0, max_steps = (np.asarray(a) for a in (y0, t0, max_steps))
    n = y0.size
    x, y = np.full(n, float(x0)), y0.astype(np.float64).copy()
    alive = np.ones(n, dtype=bool)
    hist = [[] for _ in range(n)]
    for k in range(int(max_steps.max())):
        t = t0 + k * DT
        alive &= (x >= bx0) & (x <= bx1) & (y >= by0) & (y <= by1) & (k < max_steps)
        u, v = (np.asarray(a, dtype=np.float64) for a in flow.velocity(x, y, t))
        alive &= np.isfinite(u) & np.isfinite(v)
        if not alive.any():
            break
        for i in np.flatnonzero(alive):
            hist[i].append((x[i], y[i], t[i], u[i], v[i]))
        x = np.where(alive, x + np.nan_to_num(u) * DT, x)
        y = np.where(alive, y + np.nan_to_num(v) * DT, y)
    return [tuple(np.array(c) for c in zip(*h)) if h else (np.empty(0),) * 5 for h in hist]


def true_grid(flow, cfg: GPRConfig, cx, cy, t):
    """True (u, v) on each evaluation's grid (B, 2, N, N), NaN outside the water or the bounds."""
    off = cfg.offsets()
    X = np.asarray(cx)[:, None, None] + off[None, None, :]
    Y = np.asarray(cy)[:, None, None] + off[None, :, None]
    X, Y = np.broadcast_arrays(X, Y)
    T = np.broadcast_to(np.asarray(t)[:, None, None], X.shape)
    u, v = flow.velocity(X.ravel(), Y.ravel(), T.ravel())
    out = np.stack([np.asarray(a, dtype=np.float64).reshape(X.shape) for a in (u, v)], 1)
    bx0, bx1, by0, by1 = flow.bounds
    inside = (X >= bx0) & (X <= bx1) & (Y >= by0) & (Y <= by1)
    out = np.where(inside[:, None], out, np.nan)
    return out


def reconstruct(tracks, evals, cfg: GPRConfig):
    """Posterior mean (B, 2, N, N) and window mean (B, 2) for the evaluations (track id, step)."""
    B = len(evals)
    rec = BatchedFlowReconstructor(B, cfg)
    tid = np.array([e[0] for e in evals])
    k = np.array([e[1] for e in evals])
    for j in range(cfg.t_limit):
        idx = k - cfg.t_limit + 1 + j
        cols = [np.array([tracks[i][c][s] for i, s in zip(tid, idx)]) for c in range(5)]
        rec.add(*cols)
    cx = np.array([tracks[i][0][s] for i, s in zip(tid, k)])
    cy = np.array([tracks[i][1][s] for i, s in zip(tid, k)])
    mean, _ = rec.predict(cx, cy, return_std=False)
    prior = np.stack([rec.window(b)[1].mean(0) for b in range(B)])
    return mean, prior


def mae(pred, truth, within=None):
    """Per evaluation: mean |pred - truth| over finite truth cells (and ``within``) and both components."""
    err = np.abs(pred - truth)
    ok = np.isfinite(truth)
    if within is not None:
        ok &= within
    return np.where(ok, err, 0.0).sum(axis=(1, 2, 3)) / np.maximum(ok.sum(axis=(1, 2, 3)), 1)


def near_mask(cfg: GPRConfig, radius: float):
    """(1, 1, N, N): cells within ``radius`` of the grid centre (the drifter)."""
    off = cfg.offsets()
    return (np.hypot(off[None, :], off[:, None]) <= radius)[None, None]


def study_flow(name, args, base: GPRConfig):
    flow = make_flow(name, progress=False)
    record = getattr(flow, "duration", 1000.0)
    y0s, t0s = np.meshgrid(RELEASE_Y, START_TIMES)
    steps = ((record - t0s.ravel()) / DT).astype(int)
    tracks, meta = [], []
    for y0, t0, tr in zip(y0s.ravel(), t0s.ravel(), drift(flow, 10.0, y0s.ravel(), t0s.ravel(), steps)):
        if len(tr[0]) > FIRST_EVAL:
            tracks.append(tr)
            meta.append((float(y0), float(t0), len(tr[0])))
    evals = [(i, k) for i, tr in enumerate(tracks) for k in range(FIRST_EVAL, len(tr[0]), args.every)]
    track_of = np.array([e[0] for e in evals])
    runs = {f"t_limit={T}": replace(base, t_limit=T) for T in T_LIMITS}
    runs.update({f"extent={E:g}": replace(base, extent=E) for E in EXTENTS if E != base.extent})
    runs.update({f"length_scale x{f:g}": replace(base, length_scale=tuple(f * l for l in base.length_scale))
                 for f in LENGTH_FACTORS if f != 1.0})
    errs = {key: np.empty(len(evals)) for key in runs}
    near_err = {key: np.empty(len(evals)) for key in runs}
    base_err = {key: np.empty(len(evals)) for key in runs}
    base_near = {key: np.empty(len(evals)) for key in runs}
    structure = np.empty(len(evals))
    chunks = [evals[i:i + args.chunk] for i in range(0, len(evals), args.chunk)]
    extents = sorted({c.extent for c in runs.values()})
    with tqdm(total=len(chunks) * len(runs), desc=name) as bar:
        pos = 0
        for chunk in chunks:
            sl = slice(pos, pos + len(chunk))
            tid = [e[0] for e in chunk]
            ks = [e[1] for e in chunk]
            cx = np.array([tracks[i][0][k] for i, k in zip(tid, ks)])
            cy = np.array([tracks[i][1][k] for i, k in zip(tid, ks)])
            ct = np.array([tracks[i][2][k] for i, k in zip(tid, ks)])
            truths = {E: true_grid(flow, replace(base, extent=E), cx, cy, ct) for E in extents}
            near = {E: near_mask(replace(base, extent=E), args.near) for E in extents}
            t_near = np.where(near[base.extent], truths[base.extent], np.nan)
            with np.errstate(invalid="ignore"):
                structure[sl] = np.nan_to_num(np.nanstd(t_near, axis=(2, 3)).sum(1))
            for key, cfg in runs.items():
                mean, prior = reconstruct(tracks, chunk, cfg)
                truth = truths[cfg.extent]
                flat = np.broadcast_to(prior[:, :, None, None], mean.shape)
                errs[key][sl] = mae(mean, truth)
                near_err[key][sl] = mae(mean, truth, near[cfg.extent])
                base_err[key][sl] = mae(flat, truth)
                base_near[key][sl] = mae(flat, truth, near[cfg.extent])
                bar.update()
            pos += len(chunk)
    summary = {}
    for key in runs:
        per_track = [errs[key][track_of == i].mean() for i in range(len(tracks))]
        per_track_near = [near_err[key][track_of == i].mean() for i in range(len(tracks))]
        summary[key] = {"mae": float(errs[key].mean()), "mae_track_std": float(np.std(per_track)),
                        "mae_near": float(near_err[key].mean()), "mae_near_track_std": float(np.std(per_track_near)),
                        "window_mean_mae": float(base_err[key].mean()),
                        "window_mean_mae_near": float(base_near[key].mean())}
    showcase = evals[int(np.argmax(structure))]
    return flow, tracks, meta, len(evals), summary, showcase


def reconstruction_figure(flow, name, track, k0, cfg: GPRConfig, path: Path):
    """Truth (top), reconstruction (middle) and its std (bottom) at steps k0, k0+10, k0+20."""
    fig, axes = plt.subplots(3, 3, figsize=(10.5, 10), constrained_layout=True)
    vmax = float(flow.peak_speed)
    for col, k in enumerate((k0, k0 + 10, k0 + 20)):
        rec = FlowReconstructor(cfg)
        for s in range(k - cfg.t_limit + 1, k + 1):
            rec.add(*(track[c][s] for c in range(5)))
        cx, cy, t = track[0][k], track[1][k], track[2][k]
        mean, std = rec.predict(cx, cy)
        truth = true_grid(flow, cfg, [cx], [cy], [t])[0]
        xs, ys = rec.grid_coordinates(cx, cy)
        ext = (xs[0] - cfg.resolution / 2, xs[-1] + cfg.resolution / 2, ys[0] - cfg.resolution / 2,
               ys[-1] + cfg.resolution / 2)
        err = mae(mean[None], truth[None])[0]
        q = slice(None, None, max(1, cfg.grid_size // 12))
        for row, (field, title) in enumerate(((truth, "ground truth"), (mean, f"GPR mean, MAE {err:.3f} m/s"))):
            ax = axes[row, col]
            speed = np.hypot(field[0], field[1])
            im = ax.imshow(speed, origin="lower", extent=ext, vmin=0, vmax=vmax, cmap="viridis")
            ax.quiver(xs[q], ys[q], field[0][q, q], field[1][q, q], color="w", scale=vmax * 15)
            ax.set_title(f"step t{'+' + str(k - k0) if k > k0 else ''}: {title}", fontsize=9)
        ax = axes[2, col]
        im_s = ax.imshow(np.hypot(std[0], std[1]), origin="lower", extent=ext, vmin=0,
                         vmax=float(np.hypot(*rec.signal_std)), cmap="magma")
        ax.set_title("GPR std |(std vx, std vy)|", fontsize=9)
        pos, _, _ = rec.window()
        for ax in axes[:, col]:
            ax.plot(pos[:, 0], pos[:, 1], ".", color="r", ms=2)
            ax.plot(cx, cy, "o", mfc="none", mec="r", ms=7)
            ax.set_xlim(ext[:2]), ax.set_ylim(ext[2:])
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
    fig.colorbar(im, ax=axes[:2, :], shrink=0.6, label="speed (m/s)")
    fig.colorbar(im_s, ax=axes[2, :], shrink=0.8, label="std (m/s)")
    fig.suptitle(f"{name}: reconstruction from the last {cfg.t_limit} samples (red dots; circle = drifter), "
                 f"{cfg.grid_size}x{cfg.grid_size} grid, {cfg.extent:g} m", fontsize=10)
    fig.savefig(path, dpi=70)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flows", nargs="+", default=list(FLOWS))
    ap.add_argument("--every", type=int, default=20, help="control steps between evaluations")
    ap.add_argument("--chunk", type=int, default=64, help="evaluations reconstructed together")
    ap.add_argument("--near", type=float, default=10.0, help="m, radius of the 'near' MAE")
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    base = GPRConfig()
    started = time.time()
    results = {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    T = np.array(T_LIMITS)
    with threadpool_limits(limits=1):
        for name in args.flows:
            flow, tracks, meta, n_eval, summary, (tid, k) = study_flow(name, args, base)
            results[name] = {"evaluations": n_eval, "drifters": [dict(y0=m[0], t0=m[1], steps=m[2]) for m in meta],
                             "showcase": {"drifter": meta[tid][:2], "step": k}, "runs": summary}
            for ax, key in zip(axes, ("mae", "mae_near")):
                m = np.array([summary[f"t_limit={t}"][key] for t in T])
                s = np.array([summary[f"t_limit={t}"][key + "_track_std"] for t in T])
                b = np.array([summary[f"t_limit={t}"]["window_mean_" + key] for t in T])
                line, = ax.plot(T, m, "o-", label=name.replace("_", " "))
                ax.fill_between(T, m - s, m + s, color=line.get_color(), alpha=0.12)
                ax.plot(T, b, "--", color=line.get_color(), lw=1)
            k0 = min(k, len(tracks[tid][0]) - 21)
            reconstruction_figure(flow, name, tracks[tid], k0, base, args.out / f"gpr_reconstruction_{name}.png")
    for ax, what in zip(axes, (f"whole {base.extent:g} m grid", f"within {args.near:g} m of the drifter")):
        ax.axvline(base.t_limit, color="k", ls=":", lw=1)
        ax.set_xlabel("t_limit (samples in the window, 0.5 s apart)")
        ax.set_ylabel("MAE of the mean vs true flow (m/s)")
        ax.set_title(f"{what} (dashed: window-mean baseline; band: drifter spread)", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.savefig(args.out / "gpr_mae_vs_tlimit.png", dpi=80)
    plt.close(fig)

    lines = ["# GPR reconstruction study", "",
             f"`python scripts/gpr_study.py` ({time.time() - started:.0f} s).  Drifters released at x = 10 m, "
             f"y in {list(RELEASE_Y)} m, start times {list(START_TIMES)} s, following the current (Euler, "
             f"{DT} s); evaluated every {args.every} steps from step {FIRST_EVAL}.  MAE (m/s) of the GPR "
             f"mean against the true field on the {base.grid_size}x{base.grid_size} grid centred on the "
             f"drifter (water cells inside the bounds), averaged over the evaluations; in brackets the std "
             f"over drifters of the per-drifter means.  'near': cells within {args.near:g} m of the drifter.  "
             "'window mean': the constant prior-mean predictor on the same cells.", ""]
    names = list(results)
    first = results[names[0]]["runs"]
    header = "| run | " + " | ".join(f"{n} all | {n} near" for n in names) + " |"
    sep = "|---|" + "---|---|" * len(names)
    lines += ["## GPR mean", "", header, sep]
    for key in first:
        cells = [f"{r['runs'][key]['mae']:.4f} ({r['runs'][key]['mae_track_std']:.4f}) | "
                 f"{r['runs'][key]['mae_near']:.4f} ({r['runs'][key]['mae_near_track_std']:.4f})"
                 for r in results.values()]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines += ["", "## Window-mean baseline", "", header, sep]
    for key in first:
        cells = [f"{r['runs'][key]['window_mean_mae']:.4f} | {r['runs'][key]['window_mean_mae_near']:.4f}"
                 for r in results.values()]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines += ["", "Evaluations per flow: " + ", ".join(f"{n} {r['evaluations']}" for n, r in results.items())
              + ".  Reconstruction figures: the evaluation with the most flow structure (std of the true "
              f"field) within {args.near:g} m of the drifter.", ""]
    (args.out / "gpr_study.md").write_text("\n".join(lines))
    (args.out / "gpr_study.json").write_text(json.dumps(results, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
