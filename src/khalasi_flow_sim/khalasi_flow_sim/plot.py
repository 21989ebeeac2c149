"""Render a flow as the paper's Fig. 4(A): a speed (or vorticity) map with arrows.

Usage::

    python -m khalasi_flow_sim.plot FLOW --out FILE.png [--time T] [--field speed|vorticity]
                                   [--param KEY=VALUE ...]

FLOW is a shipped flow name (``single_cylinder``, ``double_cylinder``,
``oscillating_cylinder``, ``double_gyre``, ``quad_gyre``) or a NetCDF path;
``--param`` passes keyword arguments to :func:`khalasi_flow_sim.make_flow`
(values parsed as YAML, e.g. ``--param refine=2 --param rescale_to=[300,0.8]``).
Land / no-water cells are grey.  Uses matplotlib's Agg canvas (no display).
"""
from __future__ import annotations

import sys
import math
from pathlib import Path

import numpy as np

from .field import FlowError, check_flow


def sample_grid(flow, t: float = 0.0, n: int = 300):
    """(x, y, u, v) sampled on a regular grid over the flow's bounds, ``n`` points along the longer side."""
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    w, h = x1 - x0, y1 - y0
    nx = max(int(round(n * w / max(w, h))), 8)
    ny = max(int(round(n * h / max(w, h))), 8)
    # cell centres, so gridded flows are sampled inside their data
    xs = x0 + (np.arange(nx) + 0.5) * w / nx
    ys = y0 + (np.arange(ny) + 0.5) * h / ny
    xx, yy = np.meshgrid(xs, ys)
    u, v = flow.velocity(xx, yy, float(t))
    return xx, yy, np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)


def render(flow, out, t: float = 0.0, field: str = "speed", title: str | None = None, n: int = 300,
           arrows: int = 32, dpi: int = 120) -> Path:
    """Draw ``flow`` at time ``t`` into the PNG ``out``; returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure
    import matplotlib as mpl

    check_flow(flow)
    if field not in ("speed", "vorticity"):
        raise ValueError(f"field must be 'speed' or 'vorticity', got {field!r}")
    xx, yy, u, v = sample_grid(flow, t, n)
    if not np.isfinite(u).any():
        raise FlowError(f"{title or type(flow).__name__}: no finite velocity to plot at t={t} s")
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    if field == "speed":
        data = np.hypot(u, v)
        cmap = mpl.colormaps["viridis"].with_extremes(bad="0.6")
        norm = None
        label = "speed (m/s)"
        arrow_colour = "white"
    else:
        dx = xx[0, 1] - xx[0, 0]
        dy = yy[1, 0] - yy[0, 0]
        data = np.gradient(v, dx, axis=1) - np.gradient(u, dy, axis=0)
        lim = float(np.nanpercentile(np.abs(data), 99)) or 1e-12
        cmap = mpl.colormaps["RdBu_r"].with_extremes(bad="0.6")
        norm = TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim)
        label = "vorticity (1/s)"
        arrow_colour = "black"
    aspect = (y1 - y0) / (x1 - x0)
    fig = Figure(figsize=(9.0, max(2.5, min(9.0, 9.0 * aspect)) + 0.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(np.ma.masked_invalid(data), origin="lower", extent=(x0, x1, y0, y1), cmap=cmap, norm=norm,
                   interpolation="nearest")
    step_x = max(xx.shape[1] // arrows, 1)
    step_y = max(int(round(step_x * 1.0)), 1)
    sl = (slice(step_y // 2, None, step_y), slice(step_x // 2, None, step_x))
    qu, qv = u[sl], v[sl]
    ok = np.isfinite(qu) & np.isfinite(qv)
    ax.quiver(xx[sl][ok], yy[sl][ok], qu[ok], qv[ok], color=arrow_colour, angles="xy", pivot="mid", width=0.0025,
              alpha=0.85)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{title or type(flow).__name__}  t = {t:g} s")
    fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    return out


def _parse_params(items) -> dict:
    import yaml

    params = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--param expects KEY=VALUE, got {item!r}")
        k, val = item.split("=", 1)
        params[k.strip()] = yaml.safe_load(val)
    if isinstance(params.get("rescale_to"), list):
        params["rescale_to"] = tuple(params["rescale_to"])
    return params


def main(argv=None) -> int:
    from .flows import make_flow

    from khalasi_msgs_py.cli import CliParser, float_in, int_in

    ap = CliParser(prog="python -m khalasi_flow_sim.plot", description=__doc__.split("\n\n")[0])
    ap.add_argument("flow", help="shipped flow name or NetCDF path")
    ap.add_argument("--out", required=True, help="output PNG")
    ap.add_argument("--time", type=float_in(-math.inf), default=0.0, help="time in seconds (default 0)")
    ap.add_argument("--field", choices=("speed", "vorticity"), default="speed")
    ap.add_argument("--param", action="append", metavar="KEY=VALUE", help="keyword for make_flow (repeatable)")
    ap.add_argument("--resolution", type=int_in(2, 100_000), default=300, help="samples along the longer side")
    args = ap.parse_args(argv)
    try:
        flow = make_flow(args.flow, **_parse_params(args.param))
        out = render(flow, args.out, t=args.time, field=args.field, title=Path(args.flow).name, n=args.resolution)
    except (FlowError, TypeError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
