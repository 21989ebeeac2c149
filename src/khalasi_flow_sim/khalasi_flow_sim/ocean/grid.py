"""Any supported horizontal grid onto a regular grid of the local frame, with east/north vectors.

* 1D latitude/longitude in the equirectangular frame: used as stored (axes
  flipped to increase, made uniform; see :mod:`.regrid`);
* 2D latitude/longitude (curvilinear, projected with lat/lon, projected with
  a grid_mapping) or any grid in the aeqd frame: grid-relative vectors rotated
  to east/north with each cell's orientation from the lat/lon fields, east/north
  rotated onto the frame's axes where they differ, then the Delaunay resampling;
* projected x/y without any lat/lon: the file's own axes (warned).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..field import FlowError
from . import warn
from .frame import Frame, centre, grid_axes
from .regrid import delaunay_regrid, uniform_axis


@dataclass
class Grid:
    """Cell-centred record ``u, v`` (n_t, n_y, n_x) on the regular axes ``xs, ys`` of ``frame``."""

    u: np.ndarray
    v: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    dx: float
    dy: float
    kind: str                                   # latlon | curvilinear | projected+latlon | projected
    frame: Frame | None                         # None: the file's own projected axes, no lat/lon
    mask: np.ndarray | None = None              # the product's mask resampled: 1 water, NaN land, (1, n_y, n_x)
    footprint: np.ndarray | None = None         # cells inside the source data (resampled grids only)
    rotated: bool = False
    lat_range: tuple | None = None
    lat2: np.ndarray | None = None
    lon2: np.ndarray | None = None
    notes: dict = field(default_factory=dict)
    mask_name: str | None = None


def _flip_and_uniform(xs, ys, arrays, what_x, what_y, where):
    if xs[-1] < xs[0]:
        xs, arrays = xs[::-1], [a[:, :, ::-1] for a in arrays]
    if ys[-1] < ys[0]:
        ys, arrays = ys[::-1], [a[:, ::-1] for a in arrays]
    xs, arrays, dx = uniform_axis(xs, arrays, 2, what_x, where)
    ys, arrays, dy = uniform_axis(ys, arrays, 1, what_y, where)
    return xs, ys, dx, dy, arrays


def regular_grid(u, v, mask, coords: dict, frame_kind: str, grid_relative, info) -> Grid:
    where, un, vn = info["where"], info["u"], info["v"]
    xdim, ydim, xc, yc = coords["xdim"], coords["ydim"], coords["xc"], coords["yc"]
    lat2, lon2, fx, fy = coords["lat2"], coords["lon2"], coords["fx"], coords["fy"]
    arrays = [u, v] + ([mask] if mask is not None else [])
    if coords["latlon_1d"] and frame_kind == "equirectangular":
        lat1 = np.asarray(yc.values, dtype=np.float64)
        lon1 = np.asarray(xc.values, dtype=np.float64)
        fr = Frame(frame_kind, *centre(lat1, lon1))
        xs, _ = fr.forward(np.full_like(lon1, fr.lat_c), lon1)
        _, ys = fr.forward(lat1, np.full_like(lat1, fr.lon_c))
        xs, ys, dx, dy, arrays = _flip_and_uniform(xs, ys, arrays, f"longitude {xdim!r}", f"latitude {ydim!r}",
                                                   where)
        if grid_relative:
            warn(f"{where}: grid_relative=True on a regular latitude/longitude grid: its axes are east/north, "
                 "no rotation needed")
        return Grid(arrays[0], arrays[1], xs, ys, dx, dy, "latlon", fr, mask=arrays[2] if mask is not None else None,
                    lat_range=(float(lat1.min()), float(lat1.max())))
    if coords["latlon_1d"] or lat2 is not None:
        rotated, notes = False, {}
        if coords["latlon_1d"]:
            lat2, lon2 = np.meshgrid(np.asarray(yc.values, float), np.asarray(xc.values, float), indexing="ij")
            kind = "latlon"
        else:
            kind = "curvilinear" if fx is None else "projected+latlon"
            sx = sy = 1.0
            if fx is not None and fy is not None:
                sx = float(np.sign(xc.values[-1] - xc.values[0]) or 1.0)
                sy = float(np.sign(yc.values[-1] - yc.values[0]) or 1.0)
            if grid_relative is None:
                grid_relative = info["kind"]
            if grid_relative is None:
                grid_relative = fx is not None  # u/v on a projected grid: ROMS-style grid-relative
                warn(f"{where}: variables {un!r}/{vn!r} do not say whether they are east/north or grid-relative; "
                     f"treating them as {'grid-relative (projected grid)' if grid_relative else 'east/north'}; "
                     "pass grid_relative= to choose")
            if grid_relative:
                ex, nx_, ey, ny_ = grid_axes(lat2, lon2, sx, sy)
                u, v = u * ex + v * ey, u * nx_ + v * ny_
                rotated = True
                notes["grid_rotation_deg"] = (float(np.degrees(np.nanmin(np.arctan2(nx_, ex)))),
                                              float(np.degrees(np.nanmax(np.arctan2(nx_, ex)))))
        fr = Frame(frame_kind, *centre(lat2, lon2))
        px, py = fr.forward(lat2, lon2)
        if frame_kind != "equirectangular":             # east/north onto the frame's own axes
            ex, ey, nx_, ny_ = fr.east_north_axes(lat2, lon2)
            u, v = u * ex + v * nx_, u * ey + v * ny_
        spacing = float(np.nanmedian(np.concatenate([np.hypot(np.diff(px, axis=1), np.diff(py, axis=1)).ravel(),
                                                     np.hypot(np.diff(px, axis=0), np.diff(py, axis=0)).ravel()])))
        n_t = u.shape[0]
        fields = [u.reshape(n_t, -1), v.reshape(n_t, -1), np.ones((1, px.size))]
        if mask is not None:
            fields.append(mask.reshape(1, -1))
        xs, ys, out = delaunay_regrid(px.ravel(), py.ravel(), fields, spacing)
        u, v = out[0], out[1]
        both = np.isnan(u) | np.isnan(v)
        u[both] = np.nan
        v[both] = np.nan
        return Grid(u, v, xs, ys, spacing, spacing, kind, fr, mask=out[3] if mask is not None else None,
                    footprint=np.isfinite(out[2][0]), rotated=rotated, notes=notes,
                    lat_range=(float(np.nanmin(lat2)), float(np.nanmax(lat2))), lat2=lat2, lon2=lon2)
    if fx is None or fy is None:
        raise FlowError(f"{where}: variable {un!r}: no horizontal coordinates: dimensions {ydim!r}/{xdim!r} are "
                        "neither latitude/longitude in degrees nor projected x/y in a length unit, and no 2D "
                        "latitude/longitude variables or CF grid_mapping were found")
    warn(f"{where}: projected grid without latitude/longitude or grid_mapping: the local frame uses the file's "
         "own x/y axes, which need not point east/north")
    xs = np.asarray(xc.values, dtype=np.float64) * fx
    ys = np.asarray(yc.values, dtype=np.float64) * fy
    xs, ys, dx, dy, arrays = _flip_and_uniform(xs, ys, arrays, f"x coordinate {xdim!r}", f"y coordinate {ydim!r}",
                                               where)
    return Grid(arrays[0], arrays[1], xs, ys, dx, dy, "projected", None,
                mask=arrays[2] if mask is not None else None)


def scale_error(grid: Grid, frame_kind: str, where) -> float:
    """Largest relative distance error of the frame over the data (warned above 10 % for equirectangular)."""
    if grid.lat_range is None or grid.frame is None:
        return 0.0
    if frame_kind == "equirectangular":
        c = np.cos(np.radians(grid.frame.lat_c))
        err = float(max(abs(c / np.cos(np.radians(la)) - 1.0) for la in grid.lat_range))
        if err > 0.10:
            warn(f"{where}: the data span latitudes {grid.lat_range[0]:.2f}-{grid.lat_range[1]:.2f}; the "
                 f"equirectangular local frame distorts east-west distances by up to {100 * err:.0f}% at its edges "
                 "(frame='aeqd' does not)")
        return err
    from pyproj import Proj

    f = Proj(f"+proj=aeqd +lat_0={grid.frame.lat_c} +lon_0={grid.frame.lon_c} +datum=WGS84").get_factors(
        grid.lon2.ravel(), grid.lat2.ravel())
    return float(np.nanmax(np.abs(np.concatenate([np.asarray(f.parallel_scale) - 1,
                                                  np.asarray(f.meridional_scale) - 1]))))
