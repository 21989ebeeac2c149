"""What the ocean-current loader finds in a dataset, and a quick-look plot.

Usage::

    python -m khalasi_flow_sim.inspect PATH [PATH ...] [--out FILE.png] [--time T] [--param KEY=VALUE ...]

PATH is a NetCDF file, a folder of files, a glob (quote it) or a Zarr store;
several PATHs are one dataset split over files (e.g. one per day).  Prints the
variables and how they were found, their units, the grid and frame, the time
span and step, the water, land and gap fractions (and how the gaps were
filled) and the peak speed; ``--out`` draws the speed at time T with arrows,
land grey and the cells that had gaps outlined.  ``--param`` passes keyword
arguments to :func:`khalasi_flow_sim.netcdf.load_netcdf_flow` (YAML values,
e.g. ``--param "bbox=[-126, 47, -124.5, 48.5]" --param frame=aeqd``).
Exit code 2 with one line on a dataset the loader refuses.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from .field import FlowError


def summary(flow) -> list[str]:
    """The lines ``inspect`` prints for a loaded NetCDF flow."""
    p = flow.params
    n_t, n_y, n_x = flow.u.shape
    lines = [f"source       {p['file']}",
             f"velocity     u = {p['u_var']!r}, v = {p['v_var']!r}  (found by {p['found_by']}; units "
             f"{p['units'][0]!r} / {p['units'][1]!r} -> x{p['velocity_units_factor'][0]:g} / "
             f"x{p['velocity_units_factor'][1]:g} to m/s"
             + ("; grid-relative, rotated to east/north" if p.get("grid_relative_rotated") else "") + ")",
             f"grid         {p['grid']} in the {p['frame']} frame: {n_x} x {n_y} cells of "
             f"{p['native_dx'] / p.get('refine', 1):.4g} x {p['native_dy'] / p.get('refine', 1):.4g} m, "
             f"{p['native_width'] / 1000:.4g} x {p['native_height'] / 1000:.4g} km"
             + (f"; max scale error {100 * p['max_scale_error']:.2g} %" if p.get("max_scale_error") else ""),
             ]
    if "origin_lat" in p:
        lines.append(f"             centre {p['centre_lat']:.4f} N {p['centre_lon']:.4f} E; (0, 0) is "
                     f"{p['origin_lat']:.4f} N {p['origin_lon']:.4f} E")
    span_h = (p["n_source_frames"] - 1) * p["native_dt"] * (p.get("time_refine", 1) if n_t > 1 else 0) / 3600
    lines += [f"time         from {p['time_origin'] or '?'}: {p['n_source_frames']} frames, step "
              f"{p['native_dt'] / 3600 * p.get('time_refine', 1):.4g} h, span {span_h:.4g} h"
              + (" (steady)" if p["n_source_frames"] == 1 else ""),
              f"chart        water {100 * p['water_fraction']:.1f} %, land {100 * (1 - p['water_fraction']):.1f} % "
              f"(from {p['land_source']})",
              f"gaps         {100 * p['gap_fraction']:.2f} % of water cell-frames; filled: "
              + ", ".join(f"{k} {v}" for k, v in p["gaps_filled"].items()),
              f"peak speed   {p['native_peak_speed']:.3f} m/s"
              + (f" (rescaled to {flow.peak_speed:.3f} m/s)" if p.get("rescale_to") else "")]
    return lines


def quick_look(flow, out, t: float = 0.0, title: str = "") -> Path:
    """Speed at time ``t`` with arrows, land grey, cells that had gaps outlined in red."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    import matplotlib as mpl

    from .plot import sample_grid

    xx, yy, u, v = sample_grid(flow, t, 300)
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    aspect = (y1 - y0) / (x1 - x0)
    fig = Figure(figsize=(9.0, max(2.5, min(9.0, 9.0 * aspect)) + 0.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(np.ma.masked_invalid(np.hypot(u, v)), origin="lower", extent=(x0, x1, y0, y1),
                   cmap=mpl.colormaps["viridis"].with_extremes(bad="0.6"), interpolation="nearest")
    gaps = getattr(flow, "gap_frames_per_cell", None)
    if gaps is not None and np.any(gaps > 0):
        ny, nx = gaps.shape
        gx = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
        gy = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
        ax.contour(gx, gy, (gaps > 0).astype(float), levels=[0.5], colors="red", linewidths=0.8)
    step = max(xx.shape[1] // 32, 1)
    sl = (slice(step // 2, None, step), slice(step // 2, None, step))
    ok = np.isfinite(u[sl]) & np.isfinite(v[sl])
    ax.quiver(xx[sl][ok], yy[sl][ok], u[sl][ok], v[sl][ok], color="white", angles="xy", pivot="mid", width=0.0025)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    p = flow.params
    ax.set_title(f"{title}  t = {t:g} s  (water {100 * p['water_fraction']:.0f} %, gaps "
                 f"{100 * p['gap_fraction']:.1f} % outlined red)")
    fig.colorbar(im, ax=ax, label="speed (m/s)", shrink=0.9)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    return out


def main(argv=None) -> int:
    from .netcdf import load_netcdf_flow
    from .plot import _parse_params

    from khalasi_msgs_py.cli import CliParser  # one-line usage errors, exit 2

    ap = CliParser(prog="python -m khalasi_flow_sim.inspect", description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="+", help="NetCDF file(s), folder, glob or Zarr store")
    ap.add_argument("--out", help="quick-look PNG")
    ap.add_argument("--time", type=float, default=0.0, help="time of the plot in seconds from the first frame")
    ap.add_argument("--param", action="append", metavar="KEY=VALUE", help="keyword for load_netcdf_flow")
    args = ap.parse_args(argv)
    source = args.paths if len(args.paths) > 1 else args.paths[0]
    bad = [item for item in args.param or [] if "=" not in item]
    if bad:
        print(f"error: --param expects KEY=VALUE, got {bad[0]!r}", file=sys.stderr)
        return 2
    try:
        params = _parse_params(args.param)
        for key in ("bbox", "time"):
            if isinstance(params.get(key), list):
                params[key] = tuple(params[key])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            flow = load_netcdf_flow(source, **params)
        for line in summary(flow):
            print(line)
        for w in caught:
            print(f"warning      {w.message}")
        if args.out:
            print(f"plot         {quick_look(flow, args.out, args.time, Path(str(args.paths[0])).name)}")
    except (FlowError, TypeError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
