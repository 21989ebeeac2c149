"""Real surface currents from CF-style NetCDF / Zarr datasets, behind the flow interface.

``load_netcdf_flow(source)`` reads surface ``u``/``v`` over time and returns a
:class:`NetCDFFlow` (a :class:`~khalasi_flow_sim.gridded.GriddedFlow` with a
chart, ``water(x, y)``) in a local ENU frame whose bounds start at (0, 0).
The pieces live in :mod:`khalasi_flow_sim.ocean`; each module's docstring
states its rules.

What it handles
---------------
* **Sources** (:mod:`~khalasi_flow_sim.ocean.sources`): a file, a folder of
  files, a glob, a list of files (e.g. one file per day) or a Zarr store,
  opened lazily and combined on time; ``bbox=(lon_min, lat_min, lon_max,
  lat_max)`` and ``time=(start, end)`` cut a region and a window before any
  data is read.
* **Variables** (:mod:`~khalasi_flow_sim.ocean.discover`): by cf-xarray (CF
  standard names, axes, coordinate criteria), with product names as a
  documented fallback; ``u_var``/``v_var`` override.  The depth level nearest
  the surface is used.
* **Units** (:mod:`~khalasi_flow_sim.ocean.units`): any speed pint reads;
  a missing ``units`` attribute warns and takes the unit from a ``long_name``
  such as "eastward_sea_water_velocity (m/s)", else assumes m/s.
* **Time** (:mod:`~khalasi_flow_sim.ocean.timeaxis`): CF decoding per file;
  missing times recovered from a regular axis or their frames dropped
  (warning); non-monotonic or repeated times refused; one step is a steady
  flow (warning); irregular steps (or a missing file) are resampled linearly
  to the median step (warning).
* **Grids**: 1D latitude/longitude; 1D projected x/y in metres (or any
  length) with 2D latitude/longitude, or with a CF ``grid_mapping`` that
  pyproj turns into latitude/longitude; curvilinear grids with 2D
  latitude/longitude.  A regular lat/lon grid in the default equirectangular
  frame is used as stored; every other grid is resampled onto a regular grid
  of the frame (:mod:`~khalasi_flow_sim.ocean.regrid`).
* **Frame** (:mod:`~khalasi_flow_sim.ocean.frame`): ``frame="equirectangular"``
  (default, as the samples were always loaded) or ``"aeqd"`` (pyproj
  azimuthal equidistant about the centre).
* **Grid-relative vectors** (``x_``/``y_`` standard names, or plain ``u``/``v``
  on a projected grid): rotated to east/north with each cell's grid
  orientation computed from the latitude/longitude fields.
* **Land and gaps** (:mod:`~khalasi_flow_sim.ocean.chart`): a static land mask
  (the product's mask variable, else the cells never wet over the record, else
  the global land mask) is the chart; NaNs inside the water are gaps, filled
  (nearest valid cell within ``gap_cells``, then linear in time across at most
  ``gap_frames`` frames, then nearest at any distance) and counted in
  ``params["gap_fraction"]`` / ``params["gaps_filled"]``.  ``velocity`` is NaN
  on land and exactly where ``water`` is False inside the bounds.  Values that
  are infinite or above 100 m/s (fill values the file does not declare) are
  missing data, with a warning.

The paper's treatment
---------------------
* ``refine=r`` resamples onto an r times finer grid (cell centres of the
  fine grid, bilinear from the coarse one) and ``time_refine=r`` onto r times
  more frames (linear); the paper used 2 for both (50 x 50 -> 100 x 100).  They
  add no information; they reproduce the paper's grids.
* ``rescale_to=(width_m, peak_speed)`` scales lengths so the domain is
  ``width_m`` wide (aspect kept) and speeds so the largest is ``peak_speed``
  (either may be None to keep it), to put the data on the training flows'
  scale (300 m, 0.8 m/s).  Time is scaled to keep the ratio of advective time
  scales: every time interval is multiplied by ``(length factor) / (speed
  factor)``, so the number of eddy turnover times ``L / U`` an episode sees is
  the same as in the ocean (``rescale_time=False`` keeps real time instead,
  which would freeze the flow over an episode).  For the RTOFS sample this maps
  its 3-hourly steps to ~20 s (~40 control steps of 0.5 s); the numbers for a
  file are in ``params["time_scale"]`` and ``params["dt_record"]``.

Errors (unreadable file, missing variables, no time axis, no coordinates,
unknown units, all-NaN data, bad time axes) raise
:class:`~khalasi_flow_sim.FlowError` with a message
``"<source>: variable '<name>': <problem>"``.
"""
from __future__ import annotations

import numpy as np

from .field import FlowError
from .gridded import GriddedFlow
from .ocean import FlowWarning, attr, sources, timeaxis, warn
from .ocean import chart as chartmod
from .ocean import discover as disc
from .ocean.frame import EARTH_RADIUS, FRAMES, latlon_from_grid_mapping
from .ocean.grid import Grid, regular_grid, scale_error
from .ocean.regrid import lerp_axis, uniform_axis
from .ocean.units import speed_factor, speed_units_from_long_name

__all__ = ["EARTH_RADIUS", "FlowWarning", "NetCDFFlow", "load_netcdf_flow", "open_source"]
IMPLAUSIBLE_SPEED = 100.0  # m/s; larger magnitudes are unflagged fill values


def _err(where, var, problem) -> FlowError:
    return FlowError(f"{where}: variable {var!r}: {problem}")


# ---- the flow ---------------------------------------------------------------------------------
class NetCDFFlow(GriddedFlow):
    """Gridded surface currents loaded from NetCDF (see :func:`load_netcdf_flow`).

    Besides the GriddedFlow members it has the chart ``water(x, y)`` and knows
    its geographic frame: :meth:`latlon_to_xy` and :meth:`xy_to_latlon` convert
    between latitude/longitude and this flow's local (possibly rescaled) x/y.
    """

    def __init__(self, *args, geo: dict | None = None, water_cells: np.ndarray | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._geo = geo
        n_y, n_x = self.u.shape[1:]
        wet = np.ones((n_y, n_x), dtype=bool) if water_cells is None else np.asarray(water_cells, dtype=bool)
        # the chart samples a 1-on-water / NaN-on-land field with velocity's own stencil, so water(x, y) is
        # True exactly where velocity is finite (inside the bounds) at every time
        m = np.where(wet, np.float32(1.0), np.float32(np.nan))[None]
        self._chart = GriddedFlow(m, m, self.bounds, 1.0, peak_speed=1.0)
        self.water_cells = wet

    def water(self, x, y):
        """True where (x, y) is navigable water at every time of the record (the static chart)."""
        return np.isfinite(self._chart.velocity(x, y, 0.0)[0])

    def latlon_to_xy(self, lat, lon):
        g = self._need_geo()
        x, y = g["frame"].forward(lat, lon)
        return (x - g["x_shift"]) * g["length_scale"], (y - g["y_shift"]) * g["length_scale"]

    def xy_to_latlon(self, x, y):
        g = self._need_geo()
        xe = np.asarray(x, dtype=np.float64) / g["length_scale"] + g["x_shift"]
        ye = np.asarray(y, dtype=np.float64) / g["length_scale"] + g["y_shift"]
        return g["frame"].inverse(xe, ye)

    def _need_geo(self):
        if self._geo is None:
            raise FlowError(f"{self.params.get('file')}: the grid has no latitude/longitude; "
                            "its local frame is the file's projection x/y")
        return self._geo


# ---- opening and cutting -------------------------------------------------------------------------
def open_source(source, u_var=None, v_var=None, time=None):
    """The source as one lazy dataset combined on time, with what was found on the way.

    Returns ``(ds, info)``: ``ds`` has its time coordinate in float seconds
    since 1970 (already checked: finite, strictly increasing); ``info`` holds
    ``where``, ``files``, ``u``, ``v``, ``kind``, ``found_by``, ``tdim``,
    ``calendar``, ``file_of_frame`` and ``cf`` (the first file after
    cf-xarray's coordinate guess).
    """
    paths, zarr = sources.resolve(source)
    where = sources.describe(paths if len(paths) > 1 else paths[0])
    parts = [sources.open_one(p, zarr, lazy=len(paths) > 1) for p in paths]
    first = parts[0]
    un, vn, kind, found_by = disc.find_velocity(first, where if len(paths) == 1 else paths[0], u_var, v_var)
    cf = disc.cf_view(first)
    U = first[un]
    tdims = [d for d in U.dims if disc.is_time(first, cf, d)]
    if not tdims:
        raise _err(where, un, f"no time axis among its dimensions {U.dims} (need a time dimension with "
                              "'<unit> since <date>' units)")
    tdim = tdims[0]
    calendar = "standard"
    decoded = []
    for p, part in zip(paths, parts):
        label = p if len(paths) > 1 else where
        if un not in part.variables or vn not in part.variables:
            raise _err(label, un if un not in part.variables else vn, "missing from this file (the other files "
                                                                      "have it)")
        if tdim not in part.variables:
            raise _err(label, tdim, "the time dimension has no coordinate values")
        units, calendar = timeaxis.time_units(part[tdim])
        t = timeaxis.decode_seconds(part[tdim].values, units, calendar, label, tdim)
        t, keep = timeaxis.recover_missing(t, label, tdim)
        if len(keep) != part.sizes[tdim]:
            part = part.isel({tdim: keep})
        timeaxis.check_increasing(t, label, tdim)
        part = part.assign_coords({tdim: (tdim, t, {"units": timeaxis.EPOCH, "calendar": calendar})})
        decoded.append((float(t[0]), p, part))
    decoded.sort(key=lambda d: d[0])
    decoded = _drop_shared_boundary_frames(decoded, un, vn, tdim)
    labels = np.concatenate([[p] * d.sizes[tdim] for _, p, d in decoded])
    ds = sources.combine([d for _, _, d in decoded], tdim, where)
    t = np.asarray(ds[tdim].values, dtype=np.float64)
    timeaxis.check_increasing(t, where, tdim, labels if len(paths) > 1 else None)
    if len(paths) > 1 and len(t) > 2:
        step = float(np.median(np.diff(t)))
        for i in np.flatnonzero(np.diff(t) > 1.5 * step):
            warn(f"{where}: time gap of {(t[i + 1] - t[i]) / 3600:.3g} h between {labels[i]} and {labels[i + 1]} "
                 f"(the step is {step / 3600:.3g} h); interpolated linearly across it")
    if time is not None:
        try:
            t0, t1 = time
        except (TypeError, ValueError):
            raise FlowError(f"{where}: time must be (start, end), got {time!r}") from None
        lo = -np.inf if t0 is None else timeaxis.parse_when(t0, calendar)
        hi = np.inf if t1 is None else timeaxis.parse_when(t1, calendar)
        sel = np.flatnonzero((t >= lo) & (t <= hi))
        if len(sel) == 0:
            raise _err(where, tdim, f"no time steps in the window {time!r} (the data span "
                                    f"{timeaxis.iso(t[0], calendar)} to {timeaxis.iso(t[-1], calendar)})")
        ds = ds.isel({tdim: sel})
        labels = labels[sel]
    info = {"where": where, "files": paths, "u": un, "v": vn, "kind": kind, "found_by": found_by, "tdim": tdim,
            "calendar": calendar, "file_of_frame": labels, "cf": cf}
    return ds, info


def _drop_shared_boundary_frames(decoded, un, vn, tdim):
    """Files whose first frame repeats the previous file's last one (both ends stored), with the same data: drop it.

    A repeated frame with different data is left for the time check to refuse.
    """
    out = [decoded[0]]
    for t0, p, part in decoded[1:]:
        prev_p, prev = out[-1][1], out[-1][2]
        if part.sizes[tdim] > 1 and float(part[tdim].values[0]) == float(prev[tdim].values[-1]):
            same = all(np.array_equal(np.asarray(prev[n].isel({tdim: -1}).values),
                                      np.asarray(part[n].isel({tdim: 0}).values), equal_nan=True) for n in (un, vn))
            if same:
                warn(f"{p}: its first frame ({timeaxis.iso(t0)}) repeats the last of {prev_p} with the same data; "
                     "dropped")
                part = part.isel({tdim: slice(1, None)})
                t0 = float(part[tdim].values[0])
        out.append((t0, p, part))
    return out


def _bbox_index(lat, lon, bbox, where):
    """(row slice, column slice) of the smallest index box holding every cell inside ``bbox``."""
    try:
        w, s, e, n = (float(b) for b in bbox)
    except (TypeError, ValueError):
        raise FlowError(f"{where}: bbox must be (lon_min, lat_min, lon_max, lat_max) in degrees, "
                        f"got {bbox!r}") from None
    if not (s < n and -90 <= s and n <= 90):
        raise FlowError(f"{where}: bbox must be (lon_min, lat_min, lon_max, lat_max) with lat_min < lat_max, "
                        f"got {bbox!r}")
    dl = (np.asarray(lon) - w) % 360.0
    width = (e - w) % 360.0 or 360.0
    inside = (np.asarray(lat) >= s) & (np.asarray(lat) <= n) & (dl <= width)
    if not inside.any():
        raise FlowError(f"{where}: no grid cells inside bbox {bbox!r} (the data span latitudes "
                        f"{np.nanmin(lat):.3f}-{np.nanmax(lat):.3f}, longitudes {np.nanmin(lon):.3f}-"
                        f"{np.nanmax(lon):.3f})")
    rows = np.flatnonzero(inside.any(axis=1))
    cols = np.flatnonzero(inside.any(axis=0))
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


# ---- loading ------------------------------------------------------------------------------------
def load_netcdf_flow(path, refine: int = 1, time_refine: int = 1, rescale_to=None, *,
                     rescale_time: bool = True, u_var: str | None = None, v_var: str | None = None,
                     grid_relative: bool | None = None, episode_s: float = 750.0, bbox=None, time=None,
                     frame: str = "equirectangular", land: str = "auto", gap_cells: float = 3.0,
                     gap_frames: int = 6) -> NetCDFFlow:
    """Load surface currents from a CF-style dataset (see the module docstring).

    Args:
        path: a file, a folder of files, a glob, a list of files or a Zarr store.
        refine: integer spatial refinement (1 = as stored; the paper used 2).
        time_refine: integer temporal refinement (the paper used 2).
        rescale_to: ``(width_m, peak_speed)`` (either may be None), e.g.
            ``(300.0, 0.8)`` for the training flows' scale; None keeps SI as is.
        rescale_time: scale time by length factor / speed factor (keeps the
            advective time scale ratio); False keeps real time.
        u_var, v_var: variable names, overriding the search.
        grid_relative: True/False forces the vector interpretation; None decides
            from the metadata.
        episode_s: episode length in seconds; ``phase_period`` is the record
            length minus this (the start-phase window), at least 0.
        bbox: ``(lon_min, lat_min, lon_max, lat_max)`` in degrees: only the cells
            of the smallest index box holding every cell inside it.
        time: ``(start, end)`` (ISO strings, datetimes or seconds since 1970;
            either may be None): only the frames inside the window.
        frame: ``"equirectangular"`` (default) or ``"aeqd"`` (pyproj).
        land: where the chart comes from: ``"auto"``, ``"variable"``,
            ``"record"`` or ``"globe"`` (see :mod:`khalasi_flow_sim.ocean.chart`).
        gap_cells, gap_frames: limits of the space and time gap-filling rules.
    """
    for key, val in (("refine", refine), ("time_refine", time_refine), ("gap_frames", gap_frames)):
        if not isinstance(val, (int, np.integer, float)) or int(val) != val or val < 1:
            raise FlowError(f"{sources.describe(path)}: {key} must be a positive integer, got {val!r}")
    if not (isinstance(gap_cells, (int, float)) and gap_cells >= 0):
        raise FlowError(f"{sources.describe(path)}: gap_cells must be >= 0, got {gap_cells!r}")
    if frame not in FRAMES:
        raise FlowError(f"{sources.describe(path)}: frame must be one of {FRAMES}, got {frame!r}")
    if land not in chartmod.LAND_MODES:
        raise FlowError(f"{sources.describe(path)}: land must be one of {chartmod.LAND_MODES}, got {land!r}")
    ds, info = open_source(path, u_var, v_var, time)
    with ds:
        return _load(ds, info, int(refine), int(time_refine), rescale_to, rescale_time, grid_relative, episode_s,
                     bbox, frame, land, float(gap_cells), int(gap_frames))


def _layout(ds, info):
    """(U, V, tdim, ydim, xdim) with extra dimensions squeezed or set to the surface level."""
    where, un, vn, tdim = info["where"], info["u"], info["v"], info["tdim"]
    U, V = ds[un], ds[vn]
    if U.dims != V.dims:
        if set(U.dims) == set(V.dims):
            V = V.transpose(*U.dims)
        else:
            raise _err(where, vn, f"dimensions {V.dims} differ from {un!r}'s {U.dims} (staggered grids are "
                                  "not supported; interpolate to cell centres first)")
    cf = info["cf"]                                      # the first file's labelled coordinates: one grid for all
    rest = [d for d in U.dims if d != tdim]
    sel = {}
    for d in list(rest):
        if U.sizes[d] == 1:
            sel[d] = 0
            rest.remove(d)
    for d in list(rest):
        if len(rest) > 2 and disc.is_z(ds, cf, d):
            k = disc.surface_index(ds, d, U.sizes[d])
            warn(f"{where}: variable {un!r}: dimension {d!r} has {U.sizes[d]} levels; using the one nearest "
                 f"the surface (index {k})")
            sel[d] = k
            rest.remove(d)
    if len(rest) != 2:
        raise _err(where, un, f"expected two horizontal dimensions besides time {tdim!r}, got {rest} "
                              f"(dimensions {U.dims})")
    ydim, xdim = rest
    return U.isel(sel).transpose(tdim, ydim, xdim), V.isel(sel).transpose(tdim, ydim, xdim), cf, ydim, xdim


def _speed_factors(U, V, info):
    factors, units_seen = [], []
    for var, name in ((U, info["u"]), (V, info["v"])):
        units = attr(var, "units")
        if units:
            fac = speed_factor(units)
            if fac is None:
                raise _err(info["where"], name, f"unknown velocity units {units!r} (not a speed; expected e.g. "
                                                "m/s, cm s-1, knots or km/h)")
        else:
            found = speed_units_from_long_name(attr(var, "long_name"))
            if found is not None:
                units, fac = found
                warn(f"{info['where']}: variable {name!r} has no units attribute; using {units!r} from its long_name")
            else:
                units, fac = "m/s (assumed)", 1.0
                warn(f"{info['where']}: variable {name!r} has no units attribute; assuming m/s")
        factors.append(fac)
        units_seen.append(units)
    return factors, units_seen


def _values(U, V, factors, info):
    """u, v in m/s (float64), NaN where missing: fill, outside valid_range, infinite or implausible (warned)."""
    where = info["where"]
    u = np.asarray(U.values, dtype=np.float64) * factors[0]
    v = np.asarray(V.values, dtype=np.float64) * factors[1]
    for arr, var, fac, name in ((u, U, factors[0], info["u"]), (v, V, factors[1], info["v"])):
        vr = var.attrs.get("valid_range")
        lo = var.attrs.get("valid_min", vr[0] if vr is not None else None)
        hi = var.attrs.get("valid_max", vr[1] if vr is not None else None)
        with np.errstate(invalid="ignore"):
            if lo is not None:
                arr[arr < float(lo) * fac] = np.nan
            if hi is not None:
                arr[arr > float(hi) * fac] = np.nan
            wild = ~np.isnan(arr) & ~(np.abs(arr) <= IMPLAUSIBLE_SPEED)
        if wild.any():
            warn(f"{where}: variable {name!r}: {int(wild.sum())} values are infinite or above "
                 f"{IMPLAUSIBLE_SPEED:g} m/s in magnitude (fill values the file does not declare?); treated as "
                 "missing data")
            arr[wild] = np.nan
    for arr, name in ((u, info["u"]), (v, info["v"])):
        if not np.isfinite(arr).any():
            raise _err(where, name, "has no finite values (all land, fill or out of valid range)")
    missing = np.isnan(u) | np.isnan(v)
    u[missing] = np.nan
    v[missing] = np.nan
    return u, v


def _coordinates(ds, info, cf, ydim, xdim) -> dict:
    """The horizontal coordinates of the velocity's grid (metadata and small 2D fields only)."""
    xc = ds[xdim] if xdim in ds.variables and ds[xdim].ndim == 1 else None
    yc = ds[ydim] if ydim in ds.variables and ds[ydim].ndim == 1 else None
    c = {"xdim": xdim, "ydim": ydim, "xc": xc, "yc": yc, "lat2": None, "lon2": None, "fx": None, "fy": None,
         "latlon_1d": xc is not None and yc is not None and disc.is_lon(cf, xc, xdim) and disc.is_lat(cf, yc, ydim)}
    if not c["latlon_1d"]:
        c["fx"] = disc.projected_length_factor(xc) if xc is not None else None
        c["fy"] = disc.projected_length_factor(yc) if yc is not None else None
        ln, lo = disc.find_2d_latlon(ds, cf, ydim, xdim)
        if ln is not None:
            c["lat2"] = np.asarray(ds[ln].transpose(ydim, xdim).values, dtype=np.float64)
            c["lon2"] = np.asarray(ds[lo].transpose(ydim, xdim).values, dtype=np.float64)
        elif c["fx"] is not None and c["fy"] is not None:
            c["lat2"], c["lon2"] = latlon_from_grid_mapping(ds, ds[info["u"]], np.asarray(xc.values, np.float64),
                                                            np.asarray(yc.values, np.float64))
    return c


def _cut_region(U, V, coords, mask_sea, bbox, where):
    """U, V, coords and mask cut to the index box of ``bbox`` (nothing read but the coordinates)."""
    xdim, ydim = coords["xdim"], coords["ydim"]
    if coords["latlon_1d"]:
        LAT, LON = np.meshgrid(np.asarray(coords["yc"].values, float), np.asarray(coords["xc"].values, float),
                               indexing="ij")
    elif coords["lat2"] is not None:
        LAT, LON = coords["lat2"], coords["lon2"]
    else:
        raise FlowError(f"{where}: bbox needs latitude/longitude, and this grid has none")
    rs, cs = _bbox_index(LAT, LON, bbox, where)
    coords = dict(coords)
    if coords["xc"] is not None:
        coords["xc"] = coords["xc"].isel({xdim: cs})
    if coords["yc"] is not None:
        coords["yc"] = coords["yc"].isel({ydim: rs})
    if coords["lat2"] is not None:
        coords["lat2"], coords["lon2"] = coords["lat2"][rs, cs], coords["lon2"][rs, cs]
    return (U.isel({ydim: rs, xdim: cs}), V.isel({ydim: rs, xdim: cs}), coords,
            mask_sea[rs, cs] if mask_sea is not None else None)


def _time_axis(ds, tdim, u, v, info):
    """(u, v on a uniform time axis, step in s, ISO time of the first frame)."""
    where = info["where"]
    tsec = np.asarray(ds[tdim].values, dtype=np.float64)
    time_origin = timeaxis.iso(tsec[0], info["calendar"])
    tsec = tsec - tsec[0]
    if len(tsec) > 1:
        tsec, (u, v), dt = uniform_axis(tsec, [u, v], 0, f"time axis {tdim!r}", where)
    else:
        dt = 1.0
        warn(f"{where}: variable {tdim!r}: a single time step ({time_origin}); the flow is steady")
    return u, v, dt, time_origin


def _chart(grid: Grid, land, n_src, where):
    """(water cells of the regular grid, where the chart came from)."""
    if grid.mask is not None:
        return np.isfinite(grid.mask[0]), f"variable {grid.mask_name!r}"
    if land == "globe" or (land == "auto" and n_src == 1 and grid.frame is not None):
        if grid.frame is None:
            raise _err(where, "u", "land='globe' needs latitude/longitude, and this grid has none")
        gx, gy = np.meshgrid(grid.xs, grid.ys)
        water = chartmod.globe_water(*grid.frame.inverse(gx, gy))
        if grid.footprint is not None:
            water &= grid.footprint
        return water, "global-land-mask"
    water, n_zero = chartmod.record_water(grid.u, grid.v)
    if n_zero:
        warn(f"{where}: {n_zero} cells are exactly 0 m/s in every frame; treated as land")
    return water, "never wet over the record"


def _refine(u, v, dt, refine, time_refine):
    """The paper's refinement: bilinear onto an r times finer grid, linear onto r times more frames."""
    n_t, n_y, n_x = u.shape
    if refine > 1:
        s_x = (np.arange(n_x * refine) + 0.5) / refine - 0.5
        s_y = (np.arange(n_y * refine) + 0.5) / refine - 0.5
        u = lerp_axis(lerp_axis(u, s_x, 2), s_y, 1)
        v = lerp_axis(lerp_axis(v, s_x, 2), s_y, 1)
    if time_refine > 1 and n_t > 1:
        s_t = np.arange((n_t - 1) * time_refine + 1) / time_refine
        u = lerp_axis(u, s_t, 0)
        v = lerp_axis(v, s_t, 0)
        dt = dt / time_refine
    return u, v, dt


def _scales(rescale_to, width, native_peak, where):
    """(length scale, speed scale) that put the record on ``rescale_to = (width_m, peak_speed)``."""
    length_scale = speed_scale = 1.0
    if rescale_to is None:
        return length_scale, speed_scale
    try:
        target_w, target_peak = rescale_to
    except (TypeError, ValueError):
        raise FlowError(f"{where}: rescale_to must be (width_m, peak_speed), got {rescale_to!r}") from None
    if target_w is not None:
        if not (np.isfinite(target_w) and target_w > 0):
            raise FlowError(f"{where}: rescale_to width must be positive, got {target_w!r}")
        length_scale = float(target_w) / width
    if target_peak is not None:
        if not (np.isfinite(target_peak) and target_peak > 0):
            raise FlowError(f"{where}: rescale_to peak speed must be positive, got {target_peak!r}")
        speed_scale = float(target_peak) / native_peak
    return length_scale, speed_scale


def _load(ds, info, refine, time_refine, rescale_to, rescale_time, grid_relative, episode_s, bbox, frame_kind,
          land, gap_cells, gap_frames):
    where, un, vn, tdim = info["where"], info["u"], info["v"], info["tdim"]
    U, V, cf, ydim, xdim = _layout(ds, info)
    coords = _coordinates(ds, info, cf, ydim, xdim)
    mask_name, mask_sea = (None, None)
    if land in ("auto", "variable"):
        mask_name, mask_sea = chartmod.find_mask_variable(ds, ydim, xdim)
        if land == "variable" and mask_name is None:
            raise _err(where, "mask", "land='variable' but no land/sea mask variable on the grid (looked for "
                                      "standard_name sea_binary_mask / land_binary_mask and names "
                                      f"{sorted(chartmod.SEA_MASK_NAMES | chartmod.LAND_MASK_NAMES)})")
    if bbox is not None:
        U, V, coords, mask_sea = _cut_region(U, V, coords, mask_sea, bbox, where)
    factors, units_seen = _speed_factors(U, V, info)
    u, v = _values(U, V, factors, info)                  # the data are read here
    n_src = u.shape[0]
    u, v, dt, time_origin = _time_axis(ds, tdim, u, v, info)
    mask = np.where(mask_sea, 1.0, np.nan)[None] if mask_sea is not None else None
    grid = regular_grid(u, v, mask, coords, frame_kind, grid_relative, info)
    grid.mask_name = mask_name
    if not np.isfinite(grid.u).any():
        raise _err(where, un, "has no finite values on the horizontal grid")
    water, land_source = _chart(grid, land, n_src, where)
    if not water.any():
        raise _err(where, un, f"no water cells (chart from {land_source})")
    u, v, gaps = chartmod.fill_gaps(grid.u, grid.v, water, gap_cells, gap_frames)
    if gaps["far"]:
        warn(f"{where}: {gaps['far']} water cell-frames ({100 * gaps['far'] / (water.sum() * u.shape[0]):.2g} %) had "
             f"no valid data within {gap_cells:g} cells or {gap_frames} frames; filled from the nearest valid data "
             "at any distance")
    width, height = u.shape[2] * grid.dx, u.shape[1] * grid.dy
    u, v, dt = _refine(u, v, dt, refine, time_refine)
    n_t = u.shape[0]
    native_peak = float(np.nanmax(np.hypot(u, v)))
    length_scale, speed_scale = _scales(rescale_to, width, native_peak, where)
    time_scale = length_scale / speed_scale if rescale_time else 1.0
    u = (u * speed_scale).astype(np.float32)
    v = (v * speed_scale).astype(np.float32)
    water_cells = np.isfinite(u[0]) & np.isfinite(v[0])
    dt_record = dt * time_scale
    duration = (n_t - 1) * dt_record
    bounds = (0.0, width * length_scale, 0.0, height * length_scale)
    params = {"file": where, "files": [str(p) for p in info["files"]], "u_var": str(un), "v_var": str(vn),
              "found_by": info["found_by"], "units": units_seen, "grid": grid.kind, "frame": frame_kind,
              "grid_relative_rotated": grid.rotated, "velocity_units_factor": factors,
              "native_dx": float(grid.dx), "native_dy": float(grid.dy), "native_dt": float(dt),
              "native_width": float(width), "native_height": float(height), "native_peak_speed": native_peak,
              "refine": refine, "time_refine": time_refine, "rescale_to": rescale_to,
              "length_scale": length_scale, "speed_scale": speed_scale, "time_scale": time_scale,
              "dt_record": dt_record, "n_frames": n_t, "n_source_frames": n_src, "time_origin": time_origin,
              "max_scale_error": scale_error(grid, frame_kind, where), "land_fraction": float(np.isnan(u).mean()),
              "land_source": land_source, "water_fraction": float(water_cells.mean()),
              "gap_fraction": gaps["gap_fraction"], "gaps_filled": {k: gaps[k] for k in ("space", "time", "far")},
              **grid.notes}
    geo = None
    if grid.frame is not None:
        x_shift = float(grid.xs[0] - 0.5 * grid.dx)      # bounds start at (0, 0): the shift for lat/lon conversion
        y_shift = float(grid.ys[0] - 0.5 * grid.dy)
        geo = {"frame": grid.frame, "x_shift": x_shift, "y_shift": y_shift, "length_scale": length_scale}
        lat0, lon0 = grid.frame.inverse(x_shift, y_shift)
        params.update(origin_lat=float(lat0), origin_lon=float(lon0), centre_lat=grid.frame.lat_c,
                      centre_lon=grid.frame.lon_c)
    flow = NetCDFFlow(u, v, bounds, dt_record, loop=False, params=params,
                      phase_period=max(duration - episode_s, 0.0), geo=geo, water_cells=water_cells)
    flow.gap_frames_per_cell = gaps["per_cell"]          # on the native grid (before refine), over the same bounds
    return flow
