"""Land versus missing data: the static chart of a record and the filling of the gaps inside its water.

The chart (where a vessel may be, at every time) comes from, in order:

1. the product's own mask variable (``land=`` "auto" or "variable"): a 2D
   variable on the velocity's horizontal grid with standard_name
   ``sea_binary_mask`` (1 = sea) or ``land_binary_mask`` (1 = land), or named
   like ``mask``/``mask_rho``/``wet``/``sea_mask`` (non-zero = sea) or
   ``land_mask``/``landmask``/``lsm`` (non-zero = land);
2. else the cells that are never wet over the record (``land="record"``): a
   cell with a finite velocity in any frame is water; in a record of more than
   one frame a cell that is exactly zero in every frame is land too (models
   that write 0 on land);
3. else, for latitude/longitude data of a single frame (where "never wet"
   cannot tell a coverage hole from land) or on request (``land="globe"``), the
   1 km global land mask of the ``global-land-mask`` package at the cell centres
   (it holds a 0.9 GB array in memory from its first use on).

A NaN velocity inside the water is a gap (radar coverage changing by the hour,
a missing swath).  Gaps are filled, each cell-frame once, by the first rule
that reaches it:

1. *space*: the nearest valid water cell of the same frame, when it is at most
   ``gap_cells`` cells away (Euclidean, ``scipy.ndimage.distance_transform_edt``);
2. *time*: linear in time between the cell's valid frames before and after,
   when they are at most ``gap_frames`` frames apart (the value held at the
   record's ends for up to ``gap_frames`` frames);
3. *far*: the nearest valid water cell of the same frame at any distance,
   or, in a frame with no valid water at all, the nearest frame in time that
   has some (counted separately: the data say little there).

The gap fraction (gap cell-frames over water cell-frames) and the counts per
rule are reported in the flow's params.
"""
from __future__ import annotations

import re

import numpy as np

from . import attr

LAND_MODES = ("auto", "variable", "record", "globe")
SEA_MASK_NAMES = {"mask", "mask_rho", "wet", "wetmask", "sea_mask", "seamask", "tmask", "water_mask", "ocean_mask",
                  "mask_water"}
LAND_MASK_NAMES = {"land_mask", "landmask", "lsm", "land", "land_sea_mask", "landsea_mask"}


def find_mask_variable(ds, ydim, xdim):
    """(name, sea (2D bool, y by x)) of the product's land/sea mask on dims (ydim, xdim), or (None, None)."""
    cands = []
    for n in ds.variables:
        var = ds[n]
        if var.ndim != 2 or set(var.dims) != {ydim, xdim}:
            continue
        sn = attr(var, "standard_name").lower()
        low = str(n).lower()
        if sn == "sea_binary_mask" or low in SEA_MASK_NAMES or re.fullmatch(r"(sea|water|ocean)[ _]?mask", low):
            cands.append((0 if sn else 1, str(n), True))
        elif sn == "land_binary_mask" or low in LAND_MASK_NAMES:
            cands.append((0 if sn else 1, str(n), False))
    if not cands:
        return None, None
    _, n, is_sea = sorted(cands)[0]
    vals = np.asarray(ds[n].transpose(ydim, xdim).values, dtype=np.float64)
    nonzero = np.isfinite(vals) & (vals != 0)
    return n, (nonzero if is_sea else np.isfinite(vals) & ~nonzero)


def globe_water(lat, lon) -> np.ndarray:
    """True where the global-land-mask package says (lat, lon) is ocean."""
    from global_land_mask import globe

    lat = np.clip(np.asarray(lat, dtype=np.float64), -90.0, 90.0)
    lon = (np.asarray(lon, dtype=np.float64) + 180.0) % 360.0 - 180.0
    return np.asarray(globe.is_ocean(lat, lon), dtype=bool)


def record_water(u, v) -> tuple[np.ndarray, int]:
    """(cells wet in some frame and not identically zero over a multi-frame record, number of all-zero cells)."""
    wet = (np.isfinite(u) & np.isfinite(v)).any(axis=0)
    if u.shape[0] > 1:
        with np.errstate(invalid="ignore"):
            zero = np.all((u == 0) & (v == 0), axis=0)
        return wet & ~zero, int((wet & zero).sum())
    return wet, 0


def fill_gaps(u, v, water, gap_cells: float = 3.0, gap_frames: int = 6):
    """Fill NaNs of ``u``/``v`` (n_t, n_y, n_x) inside ``water`` (n_y, n_x); land becomes NaN.

    Returns (u, v, stats) with stats = {"gap_fraction", "space", "time", "far",
    "per_cell"} ("space"/"time"/"far": cell-frames filled by each rule;
    "per_cell": gap frames of each cell, (n_y, n_x)).  Without gaps the
    arrays come back unchanged.
    """
    from scipy.ndimage import distance_transform_edt

    u = np.array(u, dtype=np.result_type(u, np.float32))   # dtype kept: a record without gaps comes back as it was
    v = np.array(v, dtype=np.result_type(v, np.float32))
    n_t = u.shape[0]
    u[:, ~water] = np.nan
    v[:, ~water] = np.nan
    valid = np.isfinite(u) & np.isfinite(v)
    gap = ~valid & water[None]
    n_water = int(water.sum()) * n_t
    stats = {"gap_fraction": float(gap.sum() / n_water) if n_water else 0.0, "space": 0, "time": 0, "far": 0,
             "per_cell": gap.sum(axis=0)}
    if not gap.any():
        return u, v, stats
    u[gap] = np.nan
    v[gap] = np.nan

    def nearest_in_space(k, limit):
        ok = valid[k]
        if not ok.any():
            return np.zeros_like(ok)
        dist, (iy, ix) = distance_transform_edt(~ok, return_indices=True)
        take = ~ok & water & (dist <= limit)
        u[k][take] = u[k][iy[take], ix[take]]
        v[k][take] = v[k][iy[take], ix[take]]
        return take

    filled = np.zeros_like(gap)
    for k in np.flatnonzero(gap.any(axis=(1, 2))):
        filled[k] = nearest_in_space(k, gap_cells)
    stats["space"] = int(filled.sum())
    valid = valid | filled
    if n_t > 1:
        # previous and next valid frame of every cell-frame: running max / min of frame indices
        idx = np.arange(n_t)[:, None, None]
        prev = np.maximum.accumulate(np.where(valid, idx, -1), axis=0)
        nxt = np.minimum.accumulate(np.where(valid, idx, n_t)[::-1], axis=0)[::-1]
        todo = ~valid & water[None]
        both = todo & (prev >= 0) & (nxt < n_t) & (nxt - prev <= gap_frames)
        head = todo & (prev < 0) & (nxt < n_t) & (nxt - idx <= gap_frames)      # before the first valid frame
        tail = todo & (nxt >= n_t) & (prev >= 0) & (idx - prev <= gap_frames)    # after the last one
        sel = both | head | tail
        p = np.clip(prev, 0, n_t - 1)[sel]
        q = np.clip(nxt, 0, n_t - 1)[sel]
        kk, jj, ii = np.nonzero(sel)
        w = np.where(head[sel], 1.0, np.where(tail[sel], 0.0, (kk - p) / np.maximum(q - p, 1)))
        for arr in (u, v):
            a0 = arr[p, jj, ii]
            a1 = arr[q, jj, ii]
            with np.errstate(invalid="ignore"):
                arr[kk, jj, ii] = np.where(w <= 0.0, a0, np.where(w >= 1.0, a1, (1 - w) * a0 + w * a1))
        stats["time"] = int(sel.sum())
        valid = valid | sel
    far = ~valid & water[None]
    if far.any():
        frames = np.flatnonzero(far.any(axis=(1, 2)))
        with_data = np.flatnonzero(valid.any(axis=(1, 2)))
        for k in frames:
            if valid[k].any():
                stats["far"] += int(nearest_in_space(k, np.inf).sum())
        for k in frames:
            if not valid[k].any():         # a frame with no valid water: the nearest frame that has some
                src = with_data[np.argmin(np.abs(with_data - k))]
                m = far[k]
                u[k][m] = u[src][m]
                v[k][m] = v[src][m]
                stats["far"] += int(m.sum())
    return u, v, stats
