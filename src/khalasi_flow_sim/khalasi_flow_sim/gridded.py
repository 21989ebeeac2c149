"""A flow stored as a record of velocity snapshots on a regular grid.

Shared by the lattice-Boltzmann wakes and the NetCDF currents: bilinear in
space, linear in time, NaN where a snapshot has no water.  Sampling is a
vectorised gather of four corners in two frames (>= 1e6 points/s, see
``benchmarks/flow.py``).
"""
from __future__ import annotations

import numpy as np


class GriddedFlow:
    """Velocity snapshots ``u, v`` of shape (n_t, n_y, n_x) at cell centres.

    Cell (j, i) of a snapshot is centred at ``x = x0 + (i + 0.5) dx``,
    ``y = y0 + (j + 0.5) dy``; frame k is at time ``k * dt_record``.  Points
    between the outermost cell centres and the bounds take the edge value.
    Times past the record wrap around (``loop=True``: whole periods were
    recorded) or clamp to the last frame.
    """

    def __init__(self, u, v, bounds, dt_record: float, *, loop: bool = False,
                 peak_speed: float | None = None, params: dict | None = None,
                 phase_period: float | None = None):
        u = np.asarray(u)
        v = np.asarray(v)
        if u.ndim != 3 or u.shape != v.shape:
            raise ValueError(f"u and v must be (n_t, n_y, n_x) of one shape, got {u.shape} and {v.shape}")
        self.u = u
        self.v = v
        self._bounds = tuple(float(b) for b in bounds)
        self.dt_record = float(dt_record)
        self.loop = bool(loop)
        n_t, n_y, n_x = u.shape
        x0, x1, y0, y1 = self._bounds
        self.dx = (x1 - x0) / n_x
        self.dy = (y1 - y0) / n_y
        self.duration = (n_t - 1) * self.dt_record if not loop else n_t * self.dt_record
        if peak_speed is None:
            with np.errstate(invalid="ignore"):
                peak_speed = float(np.nanmax(np.hypot(u.astype(np.float32), v.astype(np.float32))))
        self.peak_speed = float(peak_speed)
        self.params = dict(params or {})
        self.phase_period = float(phase_period if phase_period is not None else 0.0)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self._bounds

    def _frame_weights(self, t):
        n_t = self.u.shape[0]
        s = np.asarray(t, dtype=np.float64) / self.dt_record
        s = np.where(np.isfinite(s), s, 0.0)  # NaN/inf times: any frame; velocity() masks them
        if self.loop:
            s = np.mod(s, n_t)
            k0 = np.floor(s).astype(np.int64)
            w = s - k0
            k0 = np.mod(k0, n_t)
            k1 = np.mod(k0 + 1, n_t)
        else:
            s = np.clip(s, 0.0, n_t - 1)
            k0 = np.minimum(np.floor(s).astype(np.int64), n_t - 2) if n_t > 1 else np.zeros_like(s, dtype=np.int64)
            w = s - k0 if n_t > 1 else np.zeros_like(s)
            k1 = np.minimum(k0 + 1, n_t - 1)
        return k0, k1, w

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        shape = np.broadcast_shapes(x.shape, y.shape, np.shape(t))
        x = np.broadcast_to(x, shape).ravel()
        y = np.broadcast_to(y, shape).ravel()
        tt = np.broadcast_to(np.asarray(t, dtype=np.float64), shape).ravel()
        x0, x1, y0, y1 = self._bounds
        n_t, n_y, n_x = self.u.shape
        outside = ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)) | ~np.isfinite(tt)
        # fractional cell index relative to cell centres (NaN positions are outside: any cell will do)
        fi = np.clip(np.where(outside, 0.0, (x - x0) / self.dx - 0.5), 0.0, n_x - 1.0)
        fj = np.clip(np.where(outside, 0.0, (y - y0) / self.dy - 0.5), 0.0, n_y - 1.0)
        i0 = np.minimum(np.floor(fi).astype(np.int64), max(n_x - 2, 0))
        j0 = np.minimum(np.floor(fj).astype(np.int64), max(n_y - 2, 0))
        wx = fi - i0
        wy = fj - j0
        i1 = np.minimum(i0 + 1, n_x - 1)
        j1 = np.minimum(j0 + 1, n_y - 1)
        k0, k1, wt = self._frame_weights(tt)
        out = []
        for field in (self.u, self.v):
            def at(k):
                return ((1 - wy) * ((1 - wx) * field[k, j0, i0] + wx * field[k, j0, i1])
                        + wy * ((1 - wx) * field[k, j1, i0] + wx * field[k, j1, i1]))
            val = (1 - wt) * at(k0) + wt * at(k1)
            val = np.asarray(val, dtype=np.float64)
            val[outside] = np.nan
            out.append(val.reshape(shape))
        return out[0], out[1]
