"""The report's figures: trajectories over the flow, and the spawn-grid maps."""
from __future__ import annotations

import numpy as np

from .settings import PRETTY


def _flow_background(ax, flow, t, n=240):
    x0, x1, y0, y1 = flow.bounds
    ny = max(int(n * (y1 - y0) / (x1 - x0)), 20)
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(xs, ys)
    u, v = flow.velocity(X, Y, t)
    speed = np.hypot(u, v)
    im = ax.imshow(speed, origin="lower", extent=(x0, x1, y0, y1), cmap="Blues", alpha=0.85,
                   vmin=0, vmax=np.nanmax(speed) if np.isfinite(speed).any() else 1.0)
    k = max(n // 24, 1)
    ax.quiver(X[::k, ::k], Y[::k, ::k], u[::k, ::k], v[::k, ::k], color="0.35", alpha=0.6, width=0.002)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    return im


def fig_trajectories(path, flows, trajs, title_of, dt=0.5, colour="energy", ncols=1):
    """One panel per flow: trajectories over the flow at their start (energy-coloured or by outcome)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    n = len(flows)
    ncols = min(ncols, n)
    nrows = int(np.ceil(n / ncols))
    w = 10.0 if ncols == 1 else 6.0 * ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(w, (3.9 if ncols == 1 else 5.2) * nrows), squeeze=False,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    lc = None
    for ax, (key, flow) in zip(axes.ravel(), flows.items()):
        recs = trajs.get(key, [])
        im = _flow_background(ax, flow, recs[0]["t0"] if recs else 0.0)
        for r in recs:
            tr = np.asarray(r["trajectory"])
            pts = tr[:, :2]
            seg = np.stack([pts[:-1], pts[1:]], 1)
            if colour == "energy":
                e = dt * (np.abs(tr[1:, 2]) + np.abs(tr[1:, 3]))
                lc = LineCollection(seg, array=e, cmap="plasma", linewidths=2.0, norm=plt.Normalize(0, 10.0))
                ax.add_collection(lc)
            else:
                ax.plot(pts[:, 0], pts[:, 1], color="tab:green" if r["success"] else "tab:red", lw=1.6)
            ax.plot(*pts[0], "o", color="k", ms=4)
            ax.add_patch(plt.Circle(r["goal"], 5.0, color="tab:orange", alpha=0.8))
        ax.set_title(title_of(key, recs), fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(im, ax=ax, label="flow speed [m/s]", fraction=0.025)
    if colour == "energy" and lc is not None:
        fig.colorbar(lc, ax=axes.ravel().tolist(), label="thrust impulse per step [N s]", fraction=0.02,
                     location="bottom")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def fig_grid(path, maps, bounds):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(maps)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 4.4), squeeze=False, layout="constrained")
    x0, x1, y0, y1 = bounds
    for k, (key, (succ, en, _counts)) in enumerate(maps.items()):
        for row, (data, cmap, label, vmax) in enumerate(((succ, "RdYlGn", "success rate", 1.0),
                                                         (en, "viridis", "thrust impulse [N s]", None))):
            ax = axes[row, k]
            im = ax.imshow(data, origin="lower", extent=(x0, x1, y0, y1), cmap=cmap, vmin=0, vmax=vmax,
                           aspect="equal")
            ax.plot(290, 50, "*", color="tab:red", ms=12)
            ax.set_title(f"{PRETTY.get(key, key)}: {label}", fontsize=9)
            fig.colorbar(im, ax=ax, fraction=0.02)
            if row == 1:
                ax.set_xlabel("spawn x [m]")
            if k == 0:
                ax.set_ylabel("spawn y [m]")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
