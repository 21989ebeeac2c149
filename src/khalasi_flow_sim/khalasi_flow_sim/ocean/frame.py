"""Local ENU frames (metres, x east and y north at the centre) for latitude/longitude data.

``equirectangular`` (the default): ``x = R cos(lat_c) (lon - lon_c)``,
``y = R (lat - lat_c)``, R = 6 371 km.  A regular latitude/longitude grid stays
regular in it, so such a grid is used as stored (no resampling) and its x axis
is east everywhere; east-west distances are off by ``cos(lat_c) / cos(lat) - 1``
away from the centre latitude.

``aeqd``: pyproj's azimuthal-equidistant projection about the centre on the
WGS84 ellipsoid: distances and bearings from the centre are true, scale errors
elsewhere are second order (~1e-4 at 100 km).  Every grid is resampled into it
and east/north vectors are rotated onto its axes (at 200 km from the centre its
north differs from true north by ~1.5 deg at 48 N).
"""
from __future__ import annotations

import numpy as np

from ..field import FlowError

EARTH_RADIUS = 6_371_000.0  # m
FRAMES = ("equirectangular", "aeqd")


def centre(lat, lon) -> tuple[float, float]:
    """Mid-latitude and mid-longitude of the data (longitudes across the antimeridian handled)."""
    lat_c = 0.5 * (np.nanmin(lat) + np.nanmax(lat))
    ref = float(np.asarray(lon).flat[0])
    dl = (np.asarray(lon) - ref + 180.0) % 360.0 - 180.0
    lon_c = ref + 0.5 * (np.nanmin(dl) + np.nanmax(dl))
    lon_c = (lon_c + 180.0) % 360.0 - 180.0
    return float(lat_c), float(lon_c)


class Frame:
    """A local frame about (lat_c, lon_c): ``forward(lat, lon) -> (x, y)`` and ``inverse(x, y) -> (lat, lon)``."""

    def __init__(self, kind: str, lat_c: float, lon_c: float):
        if kind not in FRAMES:
            raise FlowError(f"frame must be one of {FRAMES}, got {kind!r}")
        self.kind, self.lat_c, self.lon_c = kind, float(lat_c), float(lon_c)
        if kind == "aeqd":
            from pyproj import Transformer

            crs = f"+proj=aeqd +lat_0={self.lat_c} +lon_0={self.lon_c} +datum=WGS84 +units=m +no_defs"
            self._fwd = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
            self._inv = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)

    def forward(self, lat, lon):
        lat = np.asarray(lat, dtype=np.float64)
        lon = np.asarray(lon, dtype=np.float64)
        if self.kind == "equirectangular":
            dlon = (lon - self.lon_c + 180.0) % 360.0 - 180.0
            return (EARTH_RADIUS * np.cos(np.radians(self.lat_c)) * np.radians(dlon),
                    EARTH_RADIUS * np.radians(lat - self.lat_c))
        x, y = self._fwd.transform(lon, lat)
        return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)

    def inverse(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        if self.kind == "equirectangular":
            lat = self.lat_c + np.degrees(y / EARTH_RADIUS)
            lon = self.lon_c + np.degrees(x / (EARTH_RADIUS * np.cos(np.radians(self.lat_c))))
            return lat, (lon + 180.0) % 360.0 - 180.0
        lon, lat = self._inv.transform(x, y)
        return np.asarray(lat, dtype=np.float64), (np.asarray(lon, dtype=np.float64) + 180.0) % 360.0 - 180.0

    def east_north_axes(self, lat, lon):
        """Unit vectors of local east and north in this frame at each point: (ex, ey, nx, ny).

        Finite differences of ``forward`` over 1e-4 deg (about 10 m): the
        frame's own convergence of meridians, whatever the projection.
        """
        h = 1e-4
        x0, y0 = self.forward(lat, lon)
        xe, ye = self.forward(lat, np.asarray(lon) + h)
        xn, yn = self.forward(np.asarray(lat) + h, lon)
        ex, ey = xe - x0, ye - y0
        nx, ny = xn - x0, yn - y0
        re_, rn = np.hypot(ex, ey), np.hypot(nx, ny)
        return ex / re_, ey / re_, nx / rn, ny / rn


def grid_axes(lat, lon, sx: float, sy: float):
    """Unit vectors (east, north) of the grid's +x and +y directions at every cell of 2D lat/lon fields.

    ``sx``/``sy`` are +1 or -1: the sign of the projection coordinate's change
    along the index, so the axes follow the coordinates, not the storage order.
    Central differences along both index directions (the general two-axis
    form, so the grid need not be orthogonal).
    """
    coslat = np.cos(np.radians(lat))

    def axis(ax):
        dlon = np.gradient(np.unwrap(np.radians(lon), axis=ax), axis=ax)
        dlat = np.gradient(np.radians(lat), axis=ax)
        e = coslat * dlon
        n = dlat
        r = np.hypot(e, n)
        return e / r, n / r

    ex, nx = axis(1)
    ey, ny = axis(0)
    return sx * ex, sx * nx, sy * ey, sy * ny


def latlon_from_grid_mapping(ds, var, xs_m, ys_m):
    """2D (lat, lon) of a projected grid from its CF ``grid_mapping`` variable by pyproj, or (None, None)."""
    gm = str(var.attrs.get("grid_mapping", "") or "").split(":")[0].strip()
    if not gm or gm not in ds.variables:
        return None, None
    try:
        from pyproj import CRS, Transformer

        crs = CRS.from_cf(dict(ds[gm].attrs))
        tr = Transformer.from_crs(crs, crs.geodetic_crs, always_xy=True)
        X, Y = np.meshgrid(xs_m, ys_m)
        lon, lat = tr.transform(X, Y)
    except Exception:  # noqa: BLE001 - an incomplete grid_mapping is reported by the caller as "no lat/lon"
        return None, None
    lat, lon = np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)
    if not (np.isfinite(lat).all() and np.isfinite(lon).all()):
        return None, None
    return lat, lon
