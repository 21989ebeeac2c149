"""Which variables of a dataset are the surface velocity, and which of its dimensions are time, depth, y and x.

Discovery goes through cf-xarray: CF standard names (``ds.cf.standard_names``),
axes (``axis`` attributes, ``positive`` on a vertical coordinate) and
coordinate criteria (units ``degrees_north``, ...), after
``ds.cf.guess_coord_axis()`` has labelled coordinates that carry no metadata
by their names.  The velocity pair is, in order:

1. ``u_var``/``v_var`` when given;
2. a pair of CF standard names: the usual total-current ones first
   (``eastward_sea_water_velocity`` ...; ``sea_water_x_velocity`` and
   ``x_sea_water_velocity`` mean grid-relative), then any other standard name
   with ``eastward`` and ``velocity``/``current`` whose ``northward`` twin is
   present (``surface_geostrophic_eastward_sea_water_velocity``, ...);
3. fallback for files without standard names: a ``long_name`` or variable
   name saying eastward/northward velocity or current
   (``eastward_eulerian_current_velocity``), then the common product names
   (``u``/``v``, ``water_u``/``water_v``, ``uo``/``vo``, ``ucur``/``vcur``, ...).

A variable that cannot be found raises one :class:`FlowError` naming what was
needed and the candidates seen.
"""
from __future__ import annotations

import re

import cf_xarray  # noqa: F401 - registers the .cf accessor used below
import numpy as np

from ..field import FlowError
from . import attr

# (u standard name, v standard name, grid-relative?) in order of preference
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
NOT_CURRENT = re.compile(r"wind|air|stokes|wave|ice|atmosphere|bolus|tendency|due_to_|stress|transport")
# fallback: product names, only for files without usable standard names
COMMON_NAME_PAIRS = [
    ("u", "v"), ("water_u", "water_v"), ("uo", "vo"), ("ucur", "vcur"), ("uvel", "vvel"),
    ("u_surface", "v_surface"), ("surface_u", "surface_v"), ("surf_u", "surf_v"), ("u_sea", "v_sea"),
    ("east_vel", "north_vel"), ("u_east", "v_north"), ("uc", "vc"), ("current_u", "current_v"),
    ("ugos", "vgos"), ("ssu", "ssv"), ("ewct", "nsct"),
]
TIME_NAMES = {"time", "t", "ocean_time", "mt", "times", "valid_time", "time_counter", "date"}
LAT_NAMES = {"lat", "latitude", "nav_lat", "lat_rho", "lat_u", "lat_v", "y_lat", "gphit", "lat2d"}
LON_NAMES = {"lon", "longitude", "nav_lon", "lon_rho", "lon_u", "lon_v", "x_lon", "glamt", "lon2d", "long"}
Z_NAMES = {"depth", "z", "lev", "level", "levels", "deptht", "depthu", "depthv", "s_rho", "sigma", "height", "zlev",
           "depth_below_sea", "elevation"}


def cf_view(ds) -> dict:
    """cf-xarray's axes and coordinates of the dataset, after its name-based guess labelled bare coordinates.

    ``{"axes": {"T": [...], ...}, "coordinates": {"latitude": [...], ...}}``,
    computed once (each cf-xarray query walks every variable).
    """
    try:
        guessed = ds.cf.guess_coord_axis(verbose=False)
    except Exception:  # noqa: BLE001 - a guess that fails leaves the metadata as it is
        guessed = ds
    out = {}
    for key in ("axes", "coordinates"):
        try:
            out[key] = {k: {str(n) for n in v} for k, v in getattr(guessed.cf, key).items()}
        except Exception:  # noqa: BLE001 - cf-xarray may reject odd metadata; the fallback decides then
            out[key] = {}
    return out


def _cf_names(cf: dict, getter: str, key: str) -> set:
    return cf.get(getter, {}).get(key, set())


def _describe(ds, n) -> str:
    var = ds[n]
    bits = [f"{n}{tuple(var.dims)}"]
    for k in ("standard_name", "long_name", "units"):
        if attr(var, k):
            bits.append(f"{k}={attr(var, k)!r}")
    return " ".join(bits)


def vector_kind(var) -> bool | None:
    """True: grid-relative x/y components; False: east/north; None: the metadata do not say."""
    sn = attr(var, "standard_name").lower()
    ln = attr(var, "long_name").lower()
    if "eastward" in sn or "northward" in sn or "eastward" in ln or "northward" in ln:
        return False
    if re.search(r"(^|_)x_|_x_|(^|\s)x[- ]velocity|(^|\s)[xi][- ]direction|\bxi\b", sn + " " + ln):
        return True
    return None


def find_velocity(ds, where, u_var=None, v_var=None):
    """(u name, v name, grid-relative? (None: unknown), how found)."""
    names = [str(n) for n in ds.data_vars]
    if u_var or v_var:
        for n in (u_var, v_var):
            if not n or n not in ds.variables:
                raise FlowError(f"{where}: variable {n!r}: not in the dataset (variables: "
                                f"{sorted(map(str, ds.variables))})")
        return u_var, v_var, vector_kind(ds[u_var]), "given"
    try:
        by_std = {sn: [str(n) for n in ns] for sn, ns in ds.cf.standard_names.items()}
    except Exception:  # noqa: BLE001 - see _cf_names
        by_std = {}
    by_std = {sn.lower(): [n for n in ns if n in ds.data_vars] for sn, ns in by_std.items()}
    by_std = {sn: ns for sn, ns in by_std.items() if ns}
    for su, sv, grid in STANDARD_NAME_PAIRS:
        if su in by_std and sv in by_std:
            return by_std[su][0], by_std[sv][0], grid, f"standard_name {su!r}"
    for su in sorted(by_std):
        if "eastward" in su and re.search(r"velocity|current", su) and not NOT_CURRENT.search(su):
            sv = su.replace("eastward", "northward")
            if sv in by_std:
                return by_std[su][0], by_std[sv][0], False, f"standard_name {su!r}"

    def says(n, word):
        text = (attr(ds[n], "long_name") + " " + n).lower().replace("_", " ")
        return word in text and re.search(r"velocity|current", text) and not NOT_CURRENT.search(text.replace(" ", "_"))
    east = [n for n in names if says(n, "eastward")]
    north = [n for n in names if says(n, "northward")]
    if east and north:
        return east[0], north[0], False, "long_name/name"
    lower = {n.lower(): n for n in names}
    for cu, cv in COMMON_NAME_PAIRS:
        if cu in lower and cv in lower:
            return lower[cu], lower[cv], vector_kind(ds[lower[cu]]), "product name"
    seen = [_describe(ds, n) for n in names if ds[n].ndim >= 2] or [_describe(ds, n) for n in names]
    looked = [p[0] for p in STANDARD_NAME_PAIRS]
    if north or any(sv in by_std for _, sv, _ in STANDARD_NAME_PAIRS) or any(cv in lower for _, cv in
                                                                             COMMON_NAME_PAIRS):
        raise FlowError(f"{where}: variable 'u': a northward/y velocity is present but no matching eastward/x one "
                        f"(needed a standard_name among {looked} or an eastward long_name; candidates seen: {seen})")
    products = [c[0] for c in COMMON_NAME_PAIRS]
    raise FlowError(f"{where}: variable 'u/v': no surface velocity variables found (needed an eastward/northward "
                    f"pair by standard_name {looked}, by long_name or by product name {products}; "
                    f"candidates seen: {seen})")


def is_time(ds, cf, name) -> bool:
    if name in _cf_names(cf, "axes", "T") or name in _cf_names(cf, "coordinates", "time"):
        return True
    if name not in ds.variables:
        return str(name).lower() in TIME_NAMES
    var = ds[name]
    return (attr(var, "axis").upper() == "T" or attr(var, "standard_name").lower() == "time"
            or " since " in attr(var, "units").lower() or " since " in str(var.encoding.get("units", ""))
            or str(name).lower() in TIME_NAMES)


def is_z(ds, cf, name) -> bool:
    if name in _cf_names(cf, "axes", "Z") or name in _cf_names(cf, "coordinates", "vertical"):
        return True
    if str(name).lower() in Z_NAMES:
        return True
    if name in ds.variables:
        var = ds[name]
        return (attr(var, "axis").upper() == "Z" or "positive" in var.attrs
                or attr(var, "standard_name").lower() in ("depth", "height", "altitude", "ocean_s_coordinate_g2",
                                                            "ocean_sigma_coordinate", "ocean_s_coordinate_g1"))
    return False


def surface_index(ds, name, size: int) -> int:
    """Index of the level nearest the surface: smallest |z| (depth positive down, or height <= 0 positive up)."""
    if name not in ds.variables:
        return 0
    z = np.asarray(ds[name].values, dtype=np.float64)
    return int(np.nanargmin(np.abs(z))) if np.isfinite(z).any() else 0


def is_lat(cf, var, name) -> bool:
    if name in _cf_names(cf, "coordinates", "latitude"):
        return True
    u = attr(var, "units").lower().replace(" ", "")
    return (attr(var, "standard_name").lower() in ("latitude", "grid_latitude")
            or u in ("degrees_north", "degree_north", "degrees_n", "degree_n", "degreesn")
            or str(name).lower() in LAT_NAMES)


def is_lon(cf, var, name) -> bool:
    if name in _cf_names(cf, "coordinates", "longitude"):
        return True
    u = attr(var, "units").lower().replace(" ", "")
    return (attr(var, "standard_name").lower() in ("longitude", "grid_longitude")
            or u in ("degrees_east", "degree_east", "degrees_e", "degree_e", "degreese")
            or str(name).lower() in LON_NAMES)


def projected_length_factor(var) -> float | None:
    """Metres per unit of a projected x/y coordinate (pint), or None when it is not a length."""
    from .units import length_factor

    u = attr(var, "units")
    if u:
        return length_factor(u)
    if attr(var, "standard_name").lower().startswith("projection_"):
        return 1.0
    return None


def find_2d_latlon(ds, cf, ydim, xdim):
    """Names of 2D latitude and longitude variables on (ydim, xdim), or (None, None)."""
    lat = lon = None
    for n in ds.variables:
        var = ds[n]
        if var.ndim == 2 and set(var.dims) == {ydim, xdim}:
            if lat is None and is_lat(cf, var, n):
                lat = n
            elif lon is None and is_lon(cf, var, n):
                lon = n
    if lat is None or lon is None:
        return None, None
    return lat, lon
