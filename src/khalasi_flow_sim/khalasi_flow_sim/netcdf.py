"""Real surface currents from a CF-style NetCDF file, behind the flow interface.

``load_netcdf_flow(path)`` reads surface ``u``/``v`` over time and returns a
:class:`NetCDFFlow` (a :class:`~khalasi_flow_sim.gridded.GriddedFlow`) in a
local ENU frame whose bounds start at (0, 0).

What it handles
---------------
* **Variables**: found by ``standard_name`` (``eastward_sea_water_velocity``,
  ``surface_eastward_sea_water_velocity``, ``sea_water_x_velocity``,
  ``x_sea_water_velocity``, ...), then by a ``long_name`` that says
  eastward/northward, then by the common names (``u``/``v``, ``water_u``/
  ``water_v``, ``uo``/``vo``, ``ucur``/``vcur``, ...).  ``u_var``/``v_var``
  override the search.
* **Grids**: 1D latitude/longitude in degrees; 1D projected x/y in metres
  (or km) with or without 2D ``latitude``/``longitude``; curvilinear grids with
  only 2D latitude/longitude.
* **Local frame** (REP-103 ENU, metres): positions come from latitude and
  longitude by an equirectangular projection about the grid centre,
  ``x = R cos(lat_c) (lon - lon_c)``, ``y = R (lat - lat_c)``, R = 6 371 km,
  then shifted so the south-west corner of the bounds is (0, 0).  Its x axis
  is east and its y axis north everywhere; east-west distances are off by
  ``cos(lat_c) / cos(lat) - 1`` away from the centre latitude (``params
  ["max_scale_error"]``; a warning above 10 %).  A regular lat/lon grid is used
  as it is; any other grid (projected or curvilinear) is resampled onto a
  regular grid in this frame by linear interpolation on the Delaunay
  triangulation of its cell centres (spacing: the median cell spacing;
  triangles longer than twice that, i.e. across the hull's concave edges, and
  cells outside the data are NaN).  A projected grid without latitude/longitude
  keeps its own x/y axes (warning: they need not point east/north).
* **Grid-relative vectors** (``x_``/``y_`` standard names, or plain ``u``/``v``
  on a projected grid that has 2D latitude/longitude): rotated to east/north
  with each cell's grid orientation computed from the latitude/longitude
  fields (central differences of the cell positions along both index
  directions; the general two-axis form, so the grid need not be orthogonal).
* **Land** (``_FillValue``/``missing_value``, values outside ``valid_range``,
  magnitudes above 100 m/s): NaN, in both components where either is.
* **Units**: m/s, cm/s, mm/s, knots, km/h in their usual spellings; a missing
  ``units`` attribute warns and takes the unit from a ``long_name`` such as
  "eastward_sea_water_velocity (m/s)", else assumes m/s; unknown units raise.
* **Other dimensions**: size-1 ones (depth) are squeezed; a depth axis with
  several levels takes the level nearest the surface (warning).
* **Time**: required; ``"<unit> since <date>"`` units, time 0 is the first
  step; unsorted steps are sorted, duplicates dropped, and irregular steps are
  resampled to the median step (warning).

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
unknown units, all-NaN data) raise :class:`~khalasi_flow_sim.FlowError` with a
message ``"<file>: variable '<name>': <problem>"``.
"""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from .field import FlowError
from .gridded import GriddedFlow

EARTH_RADIUS = 6_371_000.0  # m

# (u standard names, v standard names, grid-relative?)
STANDARD_NAME_PAIRS = [
    ("eastward_sea_water_velocity", "northward_sea_water_velocity", False),
    ("surface_eastward_sea_water_velocity", "surface_northward_sea_water_velocity", False),
    ("eastward_sea_water_velocity_assuming_no_tide", "northward_sea_water_velocity_assuming_no_tide", False),
    ("baroclinic_eastward_sea_water_velocity", "baroclinic_northward_sea_water_velocity", False),
    ("barotropic_eastward_sea_water_velocity", "barotropic_northward_sea_water_velocity", False),
    ("eastward_water_velocity", "northward_water_velocity", False),
    ("eastward_current", "northward_current", False),
    ("sea_water_x_velocity", "sea_water_y_velocity", True),
    ("x_sea_water_velocity", "y_sea_water_velocity", True),
    ("surface_sea_water_x_velocity", "surface_sea_water_y_velocity", True),
]
COMMON_NAME_PAIRS = [
    ("u", "v"), ("water_u", "water_v"), ("uo", "vo"), ("ucur", "vcur"), ("uvel", "vvel"),
    ("u_surface", "v_surface"), ("surface_u", "surface_v"), ("surf_u", "surf_v"), ("u_sea", "v_sea"),
    ("east_vel", "north_vel"), ("u_east", "v_north"), ("uc", "vc"), ("current_u", "current_v"),
    ("eastward_sea_water_velocity", "northward_sea_water_velocity"),
]
TIME_NAMES = {"time", "t", "ocean_time", "mt", "times", "valid_time", "time_counter", "date"}
LAT_NAMES = {"lat", "latitude", "nav_lat", "lat_rho", "lat_u", "lat_v", "y_lat", "gphit", "lat2d"}
LON_NAMES = {"lon", "longitude", "nav_lon", "lon_rho", "lon_u", "lon_v", "x_lon", "glamt", "lon2d", "long"}
Z_NAMES = {"depth", "z", "lev", "level", "levels", "deptht", "depthu", "depthv", "s_rho", "sigma", "height", "zlev",
           "depth_below_sea", "elevation"}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
              "min": 60.0, "mins": 60.0, "minute": 60.0, "minutes": 60.0,
              "h": 3600.0, "hr": 3600.0, "hrs": 3600.0, "hour": 3600.0, "hours": 3600.0,
              "d": 86400.0, "day": 86400.0, "days": 86400.0}
SPEED_UNITS = {"m/s": 1.0, "cm/s": 0.01, "mm/s": 0.001, "km/h": 1000.0 / 3600.0, "kn": 1852.0 / 3600.0}
IMPLAUSIBLE_SPEED = 100.0  # m/s; larger magnitudes are unflagged fill values


class FlowWarning(UserWarning):
    """A flow was loaded, but with an assumption the user should know about."""


def _warn(msg: str) -> None:
    warnings.warn(msg, FlowWarning, stacklevel=3)


def _err(path, var, problem) -> FlowError:
    return FlowError(f"{path}: variable {var!r}: {problem}")


# ---- small parsers ----------------------------------------------------------------------
def parse_speed_units(units: str) -> float | None:
    """Factor to m/s for a speed unit string, or None when it is not one we know."""
    s = units.strip().lower()
    s = re.sub(r"\b(centimet(er|re)s?)\b", "cm", s)
    s = re.sub(r"\b(millimet(er|re)s?)\b", "mm", s)
    s = re.sub(r"\b(kilomet(er|re)s?)\b", "km", s)
    s = re.sub(r"\b(met(er|re)s?)\b", "m", s)
    s = re.sub(r"\b(seconds?|secs?)\b", "s", s)
    s = re.sub(r"\b(hours?|hrs?)\b", "h", s)
    s = re.sub(r"\b(knots?|kts?|kt)\b", "kn", s)
    s = s.replace(" per ", "/").replace("**", "^")
    s = re.sub(r"\s*(\^?-1)", r"^-1", s)          # "s -1" / "s-1" / "s^-1"
    s = re.sub(r"[\s.*]+", " ", s).strip()
    m = re.fullmatch(r"(cm|mm|km|m) ?(/ ?(s|h)|(s|h)\^-1)", s)
    if m:
        return SPEED_UNITS[f"{m.group(1)}/{m.group(3) or m.group(4)}"]
    if s == "kn":
        return SPEED_UNITS["kn"]
    return None


def parse_time_units(units: str) -> tuple[float, str] | None:
    """(seconds per unit, reference date) for ``"<unit> since <date>"``, else None."""
    m = re.fullmatch(r"\s*([A-Za-z]+)\s+since\s+(.+?)\s*", units or "")
    if not m or m.group(1).lower() not in TIME_UNITS:
        return None
    return TIME_UNITS[m.group(1).lower()], m.group(2)


def _attr(var, key) -> str:
    return str(var.attrs.get(key, "") or "").strip()


# ---- finding things in the dataset ---------------------------------------------------------
def _find_velocity(ds, path, u_var, v_var):
    """Names of the u and v variables and whether they are grid-relative (None: unknown)."""
    names = list(ds.data_vars) + [c for c in ds.coords if c not in ds.data_vars]
    if u_var or v_var:
        for n in (u_var, v_var):
            if not n or n not in ds.variables:
                raise _err(path, n, f"not in the file (variables: {sorted(map(str, ds.variables))})")
        return u_var, v_var, _vector_kind(ds[u_var])
    by_std = {}
    for n in names:
        sn = _attr(ds[n], "standard_name").lower()
        if sn:
            by_std.setdefault(sn, n)
    for su, sv, grid in STANDARD_NAME_PAIRS:
        if su in by_std and sv in by_std:
            return by_std[su], by_std[sv], grid
    east = [n for n in names if re.search(r"eastward", _attr(ds[n], "long_name").lower())
            and re.search(r"velocity|current", _attr(ds[n], "long_name").lower())]
    north = [n for n in names if re.search(r"northward", _attr(ds[n], "long_name").lower())
             and re.search(r"velocity|current", _attr(ds[n], "long_name").lower())]
    if east and north:
        return east[0], north[0], False
    lower = {str(n).lower(): n for n in names}
    for cu, cv in COMMON_NAME_PAIRS:
        if cu in lower and cv in lower:
            return lower[cu], lower[cv], _vector_kind(ds[lower[cu]])
    looked = sorted({p[0] for p in STANDARD_NAME_PAIRS}) + [p[0] for p in COMMON_NAME_PAIRS]
    present = [n for n in names if n in lower.values()]
    if any(v in present for _, v, _ in STANDARD_NAME_PAIRS) or any(v.lower() in lower for _, v in COMMON_NAME_PAIRS):
        raise _err(path, "u", f"a northward/y velocity is present but no matching eastward/x one "
                              f"(looked for {looked}; variables: {sorted(map(str, names))})")
    raise _err(path, "u/v", f"no surface velocity variables found (looked for standard_name/name in {looked}, "
                            f"or a long_name with 'eastward'/'northward'; variables: {sorted(map(str, names))})")


def _vector_kind(var) -> bool | None:
    sn = _attr(var, "standard_name").lower()
    ln = _attr(var, "long_name").lower()
    if "eastward" in sn or "northward" in sn or "eastward" in ln or "northward" in ln:
        return False
    if re.search(r"(^|_)x_|_x_|(^|\s)x[- ]velocity|(^|\s)[xi][- ]direction|\bxi\b", sn + " " + ln):
        return True
    return None


def _is_time(ds, name) -> bool:
    if name not in ds.variables:
        return str(name).lower() in TIME_NAMES
    var = ds[name]
    return (_attr(var, "axis").upper() == "T" or _attr(var, "standard_name").lower() == "time"
            or " since " in _attr(var, "units").lower() or str(name).lower() in TIME_NAMES)


def _is_z(ds, name) -> bool:
    if str(name).lower() in Z_NAMES:
        return True
    if name in ds.variables:
        var = ds[name]
        return (_attr(var, "axis").upper() == "Z" or "positive" in var.attrs
                or _attr(var, "standard_name").lower() in ("depth", "height", "altitude", "ocean_s_coordinate_g2",
                                                             "ocean_sigma_coordinate", "ocean_s_coordinate_g1"))
    return False


def _is_lat(var, name) -> bool:
    u = _attr(var, "units").lower().replace(" ", "")
    return (_attr(var, "standard_name").lower() in ("latitude", "grid_latitude")
            or u in ("degrees_north", "degree_north", "degrees_n", "degree_n", "degreesn")
            or str(name).lower() in LAT_NAMES)


def _is_lon(var, name) -> bool:
    u = _attr(var, "units").lower().replace(" ", "")
    return (_attr(var, "standard_name").lower() in ("longitude", "grid_longitude")
            or u in ("degrees_east", "degree_east", "degrees_e", "degree_e", "degreese")
            or str(name).lower() in LON_NAMES)


def _length_factor(var) -> float | None:
    u = _attr(var, "units").lower()
    if u in ("m", "meter", "meters", "metre", "metres"):
        return 1.0
    if u in ("km", "kilometer", "kilometers", "kilometre", "kilometres"):
        return 1000.0
    if _attr(var, "standard_name").lower().startswith("projection_") and not u:
        return 1.0
    return None


def _find_2d_latlon(ds, ydim, xdim):
    lat = lon = None
    for n in ds.variables:
        var = ds[n]
        if var.ndim == 2 and set(var.dims) == {ydim, xdim}:
            if lat is None and _is_lat(var, n):
                lat = var.transpose(ydim, xdim).values.astype(np.float64)
            elif lon is None and _is_lon(var, n):
                lon = var.transpose(ydim, xdim).values.astype(np.float64)
    if lat is None or lon is None:
        return None, None
    return lat, lon


# ---- array helpers ----------------------------------------------------------------------------
def _lerp_axis(a: np.ndarray, s: np.ndarray, axis: int) -> np.ndarray:
    """Linear interpolation of ``a`` at fractional indices ``s`` along ``axis`` (NaN propagates)."""
    n = a.shape[axis]
    if n == 1:
        return np.repeat(a, len(s), axis=axis)
    s = np.clip(s, 0.0, n - 1.0)
    i0 = np.minimum(np.floor(s).astype(np.int64), n - 2)
    w = (s - i0).astype(a.dtype)
    shape = [1] * a.ndim
    shape[axis] = len(s)
    w = w.reshape(shape)
    return (1 - w) * np.take(a, i0, axis=axis) + w * np.take(a, i0 + 1, axis=axis)


def _uniform_axis(coord: np.ndarray, arrays, axis: int, what: str, path):
    """Make ``coord`` (increasing) uniform, resampling ``arrays`` along ``axis`` if needed.

    Steps within 1 % of each other (float32 coordinates jitter) count as
    uniform, with the end-to-end mean step.
    """
    d = np.diff(coord)
    step = float(np.median(d))
    if np.all(np.abs(d - step) <= 0.01 * abs(step)):
        step = float((coord[-1] - coord[0]) / (len(coord) - 1))
        return coord[0] + step * np.arange(len(coord)), arrays, step
    n = int(round((coord[-1] - coord[0]) / step)) + 1
    new = coord[0] + step * np.arange(n)
    s = np.interp(new, coord, np.arange(len(coord), dtype=np.float64))
    _warn(f"{path}: {what} spacing is irregular ({d.min():.6g} to {d.max():.6g}); "
          f"resampled linearly to {n} steps of {step:.6g}")
    return new, [_lerp_axis(a, s, axis) for a in arrays], step


def _enu(lat, lon, lat_c, lon_c):
    """Equirectangular local ENU metres about (lat_c, lon_c)."""
    dlon = (lon - lon_c + 180.0) % 360.0 - 180.0
    x = EARTH_RADIUS * np.cos(np.radians(lat_c)) * np.radians(dlon)
    y = EARTH_RADIUS * np.radians(lat - lat_c)
    return x, y


def _centre(lat, lon):
    lat_c = 0.5 * (np.nanmin(lat) + np.nanmax(lat))
    ref = float(np.asarray(lon).flat[0])
    dl = (np.asarray(lon) - ref + 180.0) % 360.0 - 180.0
    lon_c = ref + 0.5 * (np.nanmin(dl) + np.nanmax(dl))
    lon_c = (lon_c + 180.0) % 360.0 - 180.0
    return float(lat_c), float(lon_c)


def _grid_axes(lat, lon, sx: float, sy: float):
    """Unit vectors (east, north) of the grid's +x and +y directions at every cell.

    ``sx``/``sy`` are +1 or -1: the sign of the projection coordinate's change
    along the index, so the axes follow the coordinates, not the storage order.
    """
    coslat = np.cos(np.radians(lat))

    def axis(ax):
        dlon = (np.gradient(np.unwrap(np.radians(lon), axis=ax), axis=ax))
        dlat = np.gradient(np.radians(lat), axis=ax)
        e = coslat * dlon
        n = dlat
        r = np.hypot(e, n)
        return e / r, n / r

    ex, nx = axis(1)
    ey, ny = axis(0)
    return sx * ex, sx * nx, sy * ey, sy * ny


def _delaunay_regrid(px, py, fields, spacing):
    """Resample scattered cell values onto a regular grid (linear on the Delaunay mesh).

    ``fields``: list of arrays (n_t, n_points).  Returns (xc, yc, resampled
    fields (n_t, n_y, n_x)).  A grid node is water when the vertex of its
    triangle nearest to it (largest barycentric weight) is water, and takes the
    linear interpolation renormalised over the triangle's water vertices, so
    the coastline stays where the source puts it instead of growing by a cell.
    Nodes outside the mesh, or in triangles with an edge longer than
    ``2 * spacing`` (across the hull's concave edges), are NaN.
    """
    from scipy.spatial import Delaunay

    ok = np.isfinite(px) & np.isfinite(py)
    pts = np.column_stack([px[ok], py[ok]])
    tri = Delaunay(pts)
    xc = np.arange(pts[:, 0].min(), pts[:, 0].max() + 0.5 * spacing, spacing)
    yc = np.arange(pts[:, 1].min(), pts[:, 1].max() + 0.5 * spacing, spacing)
    gx, gy = np.meshgrid(xc, yc)
    q = np.column_stack([gx.ravel(), gy.ravel()])
    simplex = tri.find_simplex(q)
    s0 = np.maximum(simplex, 0)
    verts = tri.simplices[s0]                                          # (n_q, 3)
    corners = pts[tri.simplices]                                      # (n_tri, 3, 2)
    edge = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    bad = (simplex < 0) | (edge[s0] > 2.0 * spacing)
    T = tri.transform[s0]                                              # (n_q, 3, 2)
    b = np.einsum("qij,qj->qi", T[:, :2], q - T[:, 2])
    w = np.column_stack([b, 1.0 - b.sum(axis=1)])                      # (n_q, 3)
    w = np.clip(w, 0.0, 1.0)
    nearest = np.argmax(w, axis=1)
    out = []
    for f in fields:
        fv = f[:, ok][:, verts]                                        # (n_t, n_q, 3)
        wet = np.isfinite(fv)
        num = (np.where(wet, fv, 0.0) * w).sum(axis=2)
        den = (wet * w).sum(axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = num / den
        r[~np.take_along_axis(wet, nearest[None, :, None], axis=2)[:, :, 0]] = np.nan
        r[:, bad] = np.nan
        out.append(r.reshape(f.shape[0], len(yc), len(xc)).astype(np.float32))
    return xc, yc, out


# ---- the flow ---------------------------------------------------------------------------------
class NetCDFFlow(GriddedFlow):
    """Gridded surface currents loaded from NetCDF (see :func:`load_netcdf_flow`).

    Besides the GriddedFlow members it knows its geographic frame:
    :meth:`latlon_to_xy` and :meth:`xy_to_latlon` convert between latitude/
    longitude and this flow's local (possibly rescaled) x/y.
    """

    def __init__(self, *args, geo: dict | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._geo = geo

    def latlon_to_xy(self, lat, lon):
        g = self._need_geo()
        x, y = _enu(np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64), g["lat_c"], g["lon_c"])
        return (x - g["x_shift"]) * g["length_scale"], (y - g["y_shift"]) * g["length_scale"]

    def xy_to_latlon(self, x, y):
        g = self._need_geo()
        xe = np.asarray(x, dtype=np.float64) / g["length_scale"] + g["x_shift"]
        ye = np.asarray(y, dtype=np.float64) / g["length_scale"] + g["y_shift"]
        lat = g["lat_c"] + np.degrees(ye / EARTH_RADIUS)
        lon = g["lon_c"] + np.degrees(xe / (EARTH_RADIUS * np.cos(np.radians(g["lat_c"]))))
        return lat, (lon + 180.0) % 360.0 - 180.0

    def _need_geo(self):
        if self._geo is None:
            raise FlowError(f"{self.params.get('file')}: the grid has no latitude/longitude; "
                            "its local frame is the file's projection x/y")
        return self._geo


def load_netcdf_flow(path, refine: int = 1, time_refine: int = 1, rescale_to=None, *,
                     rescale_time: bool = True, u_var: str | None = None, v_var: str | None = None,
                     grid_relative: bool | None = None, episode_s: float = 750.0) -> NetCDFFlow:
    """Load surface currents from a CF-style NetCDF file (see the module docstring).

    Args:
        path: the file.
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
    """
    import xarray as xr

    path = Path(path)
    for key, val in (("refine", refine), ("time_refine", time_refine)):
        if int(val) != val or val < 1:
            raise FlowError(f"{path}: {key} must be a positive integer, got {val!r}")
    if not path.exists():
        raise FlowError(f"{path}: file not found")
    try:
        ds = xr.open_dataset(path, decode_times=False, mask_and_scale=True)
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad file to the user
        raise FlowError(f"{path}: cannot be read as NetCDF ({type(e).__name__}: {e})") from e
    with ds:
        return _load(ds, path, int(refine), int(time_refine), rescale_to, rescale_time, u_var, v_var,
                     grid_relative, episode_s)


def _load(ds, path, refine, time_refine, rescale_to, rescale_time, u_var, v_var, grid_relative, episode_s):
    un, vn, kind = _find_velocity(ds, path, u_var, v_var)
    U, V = ds[un], ds[vn]
    if U.dims != V.dims:
        if set(U.dims) == set(V.dims):
            V = V.transpose(*U.dims)
        else:
            raise _err(path, vn, f"dimensions {V.dims} differ from {un!r}'s {U.dims} (staggered grids are "
                                 "not supported; interpolate to cell centres first)")
    # ---- dimensions: time, extra (squeezed), y, x
    tdims = [d for d in U.dims if _is_time(ds, d)]
    if not tdims:
        raise _err(path, un, f"no time axis among its dimensions {U.dims} (need a time dimension with "
                             "'<unit> since <date>' units)")
    tdim = tdims[0]
    rest = [d for d in U.dims if d != tdim]
    sel = {}
    for d in list(rest):
        if U.sizes[d] == 1:
            sel[d] = 0
            rest.remove(d)
    for d in list(rest):
        if len(rest) > 2 and _is_z(ds, d):
            z = np.abs(ds[d].values.astype(np.float64)) if d in ds.variables else np.arange(U.sizes[d])
            k = int(np.nanargmin(z))
            _warn(f"{path}: variable {un!r}: dimension {d!r} has {U.sizes[d]} levels; using the one nearest "
                  f"the surface (index {k})")
            sel[d] = k
            rest.remove(d)
    if len(rest) != 2:
        raise _err(path, un, f"expected two horizontal dimensions besides time {tdim!r}, got {rest} "
                             f"(dimensions {U.dims})")
    ydim, xdim = rest
    U = U.isel(sel).transpose(tdim, ydim, xdim)
    V = V.isel(sel).transpose(tdim, ydim, xdim)
    # ---- units and masking
    factors = []
    for var, name in ((U, un), (V, vn)):
        units = _attr(var, "units")
        if units:
            fac = parse_speed_units(units)
            if fac is None:
                raise _err(path, name, f"unknown velocity units {units!r} (expected m/s, cm/s, mm/s, knots "
                                       "or km/h)")
        else:
            m = re.search(r"\(([^)]*)\)", _attr(var, "long_name"))
            fac = parse_speed_units(m.group(1)) if m else None
            if fac is not None:
                _warn(f"{path}: variable {name!r} has no units attribute; using {m.group(1)!r} from its long_name")
            else:
                fac = 1.0
                _warn(f"{path}: variable {name!r} has no units attribute; assuming m/s")
        factors.append(fac)
    u = U.values.astype(np.float64) * factors[0]
    v = V.values.astype(np.float64) * factors[1]
    for arr, var in ((u, U), (v, V)):
        vr = var.attrs.get("valid_range")
        lo = var.attrs.get("valid_min", vr[0] if vr is not None else None)
        hi = var.attrs.get("valid_max", vr[1] if vr is not None else None)
        with np.errstate(invalid="ignore"):
            if lo is not None:
                arr[arr < float(lo) * (factors[0] if var is U else factors[1])] = np.nan
            if hi is not None:
                arr[arr > float(hi) * (factors[0] if var is U else factors[1])] = np.nan
            arr[~(np.abs(arr) <= IMPLAUSIBLE_SPEED)] = np.nan
    for arr, name in ((u, un), (v, vn)):
        if not np.isfinite(arr).any():
            raise _err(path, name, "has no finite values (all land, fill or out of valid range)")
    land = np.isnan(u) | np.isnan(v)
    u[land] = np.nan
    v[land] = np.nan
    # ---- time
    if tdim not in ds.variables:
        raise _err(path, tdim, "the time dimension has no coordinate values")
    tvar = ds[tdim]
    tunits = parse_time_units(_attr(tvar, "units"))
    if tunits is None:
        raise _err(path, tdim, f"time units {_attr(tvar, 'units')!r} are not '<seconds|minutes|hours|days> since "
                               "<date>'")
    tsec = (tvar.values.astype(np.float64) - float(tvar.values[0])) * tunits[0]
    time_origin = _time_origin(float(tvar.values[0]), tunits)
    if not np.all(np.isfinite(tsec)):
        raise _err(path, tdim, "has non-finite time values")
    order = np.argsort(tsec, kind="stable")
    tsec, u, v = tsec[order], u[order], v[order]
    keep = np.concatenate([[True], np.diff(tsec) > 0])
    if not keep.all():
        _warn(f"{path}: variable {tdim!r}: {int((~keep).sum())} duplicate time steps dropped")
        tsec, u, v = tsec[keep], u[keep], v[keep]
    tsec = tsec - tsec[0]
    if len(tsec) > 1:
        tsec, (u, v), dt = _uniform_axis(tsec, [u, v], 0, f"time axis {tdim!r}", path)
    else:
        dt = 1.0
    # ---- horizontal coordinates
    xc_var = ds[xdim] if xdim in ds.variables and ds[xdim].ndim == 1 else None
    yc_var = ds[ydim] if ydim in ds.variables and ds[ydim].ndim == 1 else None
    geo = None
    rotated = False
    notes = {}
    if xc_var is not None and yc_var is not None and _is_lon(xc_var, xdim) and _is_lat(yc_var, ydim):
        lat1 = yc_var.values.astype(np.float64)
        lon1 = xc_var.values.astype(np.float64)
        lat_c, lon_c = _centre(lat1, lon1)
        xs, _ = _enu(np.full_like(lon1, lat_c), lon1, lat_c, lon_c)
        _, ys = _enu(lat1, np.full_like(lat1, lon_c), lat_c, lon_c)
        if xs[-1] < xs[0]:
            xs, u, v = xs[::-1], u[:, :, ::-1], v[:, :, ::-1]
        if ys[-1] < ys[0]:
            ys, lat1, u, v = ys[::-1], lat1[::-1], u[:, ::-1], v[:, ::-1]
        xs, (u, v), dx = _uniform_axis(xs, [u, v], 2, f"longitude {xdim!r}", path)
        ys, (u, v), dy = _uniform_axis(ys, [u, v], 1, f"latitude {ydim!r}", path)
        if grid_relative:
            _warn(f"{path}: grid_relative=True on a regular latitude/longitude grid: its axes are east/north, "
                  "no rotation needed")
        lat_range = (float(lat1.min()), float(lat1.max()))
        geo = {"lat_c": lat_c, "lon_c": lon_c}
        grid_type = "latlon"
    else:
        lat2, lon2 = _find_2d_latlon(ds, ydim, xdim)
        sx = sy = 1.0
        fx = _length_factor(xc_var) if xc_var is not None else None
        fy = _length_factor(yc_var) if yc_var is not None else None
        if xc_var is not None and yc_var is not None and fx is not None and fy is not None:
            sx = float(np.sign(xc_var.values[-1] - xc_var.values[0]) or 1.0)
            sy = float(np.sign(yc_var.values[-1] - yc_var.values[0]) or 1.0)
        if lat2 is None:
            if fx is None or fy is None:
                raise _err(path, un, f"no horizontal coordinates: dimensions {ydim!r}/{xdim!r} are neither "
                                     "latitude/longitude in degrees nor projected x/y in m or km, and no 2D "
                                     "latitude/longitude variables were found")
            _warn(f"{path}: projected grid without latitude/longitude: the local frame uses the file's own x/y "
                  "axes, which need not point east/north")
            xs = xc_var.values.astype(np.float64) * fx
            ys = yc_var.values.astype(np.float64) * fy
            if xs[-1] < xs[0]:
                xs, u, v = xs[::-1], u[:, :, ::-1], v[:, :, ::-1]
            if ys[-1] < ys[0]:
                ys, u, v = ys[::-1], u[:, ::-1], v[:, ::-1]
            xs, (u, v), dx = _uniform_axis(xs, [u, v], 2, f"x coordinate {xdim!r}", path)
            ys, (u, v), dy = _uniform_axis(ys, [u, v], 1, f"y coordinate {ydim!r}", path)
            grid_type = "projected"
            lat_range = None
        else:
            if grid_relative is None:
                grid_relative = kind
            if grid_relative is None:
                grid_relative = fx is not None  # u/v on a projected grid: ROMS-style grid-relative
                _warn(f"{path}: variables {un!r}/{vn!r} do not say whether they are east/north or grid-relative; "
                      f"treating them as {'grid-relative (projected grid)' if grid_relative else 'east/north'}; "
                      "pass grid_relative= to choose")
            if grid_relative:
                ex, nx_, ey, ny_ = _grid_axes(lat2, lon2, sx, sy)
                ue = u * ex + v * ey
                vn_ = u * nx_ + v * ny_
                u, v = ue, vn_
                rotated = True
                notes["grid_rotation_deg"] = (float(np.degrees(np.nanmin(np.arctan2(nx_, ex)))),
                                              float(np.degrees(np.nanmax(np.arctan2(nx_, ex)))))
            lat_c, lon_c = _centre(lat2, lon2)
            px, py = _enu(lat2, lon2, lat_c, lon_c)
            spacing = float(np.nanmedian(np.concatenate([np.hypot(np.diff(px, axis=1), np.diff(py, axis=1)).ravel(),
                                                         np.hypot(np.diff(px, axis=0), np.diff(py, axis=0)).ravel()])))
            n_t = u.shape[0]
            xs, ys, (u, v) = _delaunay_regrid(px.ravel(), py.ravel(), [u.reshape(n_t, -1), v.reshape(n_t, -1)],
                                              spacing)
            both = np.isnan(u) | np.isnan(v)
            u[both] = np.nan
            v[both] = np.nan
            dx = dy = spacing
            lat_range = (float(np.nanmin(lat2)), float(np.nanmax(lat2)))
            geo = {"lat_c": lat_c, "lon_c": lon_c}
            grid_type = "curvilinear" if fx is None else "projected+latlon"
    if not np.isfinite(u).any():
        raise _err(path, un, "has no finite values on the horizontal grid")
    # ---- frame: bounds from (0, 0); remember the shift for lat/lon conversion
    x_shift = float(xs[0] - 0.5 * dx)
    y_shift = float(ys[0] - 0.5 * dy)
    n_t, n_y, n_x = u.shape
    width, height = n_x * dx, n_y * dy
    max_scale_error = 0.0
    if lat_range is not None:
        c = np.cos(np.radians(geo["lat_c"]))
        max_scale_error = float(max(abs(c / np.cos(np.radians(la)) - 1.0) for la in lat_range))
        if max_scale_error > 0.10:
            _warn(f"{path}: the data span latitudes {lat_range[0]:.2f}-{lat_range[1]:.2f}; the equirectangular "
                  f"local frame distorts east-west distances by up to {100 * max_scale_error:.0f}% at its edges")
    # ---- the paper's refinement
    if refine > 1:
        s_x = (np.arange(n_x * refine) + 0.5) / refine - 0.5
        s_y = (np.arange(n_y * refine) + 0.5) / refine - 0.5
        u = _lerp_axis(_lerp_axis(u, s_x, 2), s_y, 1)
        v = _lerp_axis(_lerp_axis(v, s_x, 2), s_y, 1)
        n_y, n_x = u.shape[1:]
    if time_refine > 1 and n_t > 1:
        s_t = np.arange((n_t - 1) * time_refine + 1) / time_refine
        u = _lerp_axis(u, s_t, 0)
        v = _lerp_axis(v, s_t, 0)
        dt = dt / time_refine
        n_t = u.shape[0]
    native_peak = float(np.nanmax(np.hypot(u, v)))
    # ---- rescaling to the training flows' scale
    length_scale = speed_scale = 1.0
    if rescale_to is not None:
        try:
            target_w, target_peak = rescale_to
        except (TypeError, ValueError):
            raise FlowError(f"{path}: rescale_to must be (width_m, peak_speed), got {rescale_to!r}") from None
        if target_w is not None:
            if not (np.isfinite(target_w) and target_w > 0):
                raise FlowError(f"{path}: rescale_to width must be positive, got {target_w!r}")
            length_scale = float(target_w) / width
        if target_peak is not None:
            if not (np.isfinite(target_peak) and target_peak > 0):
                raise FlowError(f"{path}: rescale_to peak speed must be positive, got {target_peak!r}")
            speed_scale = float(target_peak) / native_peak
    time_scale = length_scale / speed_scale if rescale_time else 1.0
    u = (u * speed_scale).astype(np.float32)
    v = (v * speed_scale).astype(np.float32)
    dt_record = dt * time_scale
    duration = (n_t - 1) * dt_record
    bounds = (0.0, width * length_scale, 0.0, height * length_scale)
    params = {"file": str(path), "u_var": str(un), "v_var": str(vn), "grid": grid_type,
              "grid_relative_rotated": rotated, "velocity_units_factor": factors,
              "native_dx": float(dx), "native_dy": float(dy), "native_dt": float(dt * 1.0),
              "native_width": float(width), "native_height": float(height), "native_peak_speed": native_peak,
              "refine": refine, "time_refine": time_refine, "rescale_to": rescale_to,
              "length_scale": length_scale, "speed_scale": speed_scale, "time_scale": time_scale,
              "dt_record": dt_record, "n_frames": n_t, "time_origin": time_origin,
              "max_scale_error": max_scale_error, "land_fraction": float(np.isnan(u).mean()), **notes}
    if geo is not None:
        geo.update(x_shift=x_shift, y_shift=y_shift, length_scale=length_scale)
        lat0 = geo["lat_c"] + np.degrees(y_shift / EARTH_RADIUS)
        lon0 = geo["lon_c"] + np.degrees(x_shift / (EARTH_RADIUS * np.cos(np.radians(geo["lat_c"]))))
        params.update(origin_lat=float(lat0), origin_lon=float((lon0 + 180.0) % 360.0 - 180.0),
                      centre_lat=geo["lat_c"], centre_lon=geo["lon_c"])
    return NetCDFFlow(u, v, bounds, dt_record, loop=False, params=params,
                      phase_period=max(duration - episode_s, 0.0), geo=geo)


def _time_origin(t0: float, tunits) -> str:
    """ISO time of the first step, best effort ('' when the reference date does not parse)."""
    try:
        import pandas as pd

        ref = pd.Timestamp(re.sub(r"\s*(UTC|utc|Z)$", "", tunits[1]).strip())
        if ref.tzinfo is not None:
            ref = ref.tz_convert(None)
        return (ref + pd.Timedelta(seconds=t0 * tunits[0])).isoformat()
    except Exception:  # noqa: BLE001 - informational only
        return ""
