"""Regular axes and regular grids: what every record becomes before it is a flow.

A record whose axis steps differ by more than 1 % is resampled linearly to its
median step (warning); a projected or curvilinear grid is resampled onto a
regular grid of the local frame by linear interpolation on the Delaunay
triangulation of its cell centres.
"""
from __future__ import annotations

import numpy as np

from . import warn


def lerp_axis(a: np.ndarray, s: np.ndarray, axis: int) -> np.ndarray:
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


def uniform_axis(coord: np.ndarray, arrays, axis: int, what: str, path):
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
    warn(f"{path}: {what} spacing is irregular ({d.min():.6g} to {d.max():.6g}); "
          f"resampled linearly to {n} steps of {step:.6g}")
    return new, [lerp_axis(a, s, axis) for a in arrays], step


def delaunay_regrid(px, py, fields, spacing):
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


