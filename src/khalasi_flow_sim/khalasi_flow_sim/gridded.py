"""A flow stored as a record of velocity snapshots on a regular grid.

Shared by the lattice-Boltzmann wakes and the NetCDF currents: bilinear in
space, linear in time, NaN where a snapshot has no water (a point is NaN when
any corner of its interpolation stencil is).  Sampling is a vectorised gather
of four corners in two frames; u and v are stored interleaved so one gather
of a 2-value word fetches both (>= 1e6 points/s, see ``benchmarks/flow.py``).
"""
from __future__ import annotations

import warnings

import numpy as np


_PAIR_WORD = {2: np.uint32, 4: np.uint64, 8: np.complex128}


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
        dtype = np.result_type(u, v)
        if dtype not in (np.float16, np.float32, np.float64):
            dtype = np.dtype(np.float64)
        uv = np.empty(u.shape + (2,), dtype=dtype)
        uv[..., 0] = u
        uv[..., 1] = v
        # (u, v) of a cell as one machine word, so a single gather fetches both
        self._uv_word = uv.reshape(-1, 2).view(_PAIR_WORD[uv.dtype.itemsize]).reshape(-1)
        self._uv_dtype = uv.dtype
        self.u = uv[..., 0]   # views into the interleaved record
        self.v = uv[..., 1]
        self._bounds = tuple(float(b) for b in bounds)
        self.dt_record = float(dt_record)
        self.loop = bool(loop)
        n_t, n_y, n_x = u.shape
        x0, x1, y0, y1 = self._bounds
        self.dx = (x1 - x0) / n_x
        self.dy = (y1 - y0) / n_y
        self.duration = (n_t - 1) * self.dt_record if not loop else n_t * self.dt_record
        if peak_speed is None:
            peak = -np.inf
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)   # an all-NaN chunk
                for k in range(0, n_t, 64):                       # chunks: no record-sized temporaries
                    c = uv[k:k + 64].astype(np.float32)
                    peak = max(peak, float(np.nanmax(np.hypot(c[..., 0], c[..., 1]))))
            peak_speed = peak if np.isfinite(peak) else float("nan")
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

    def _axis_weights(self, q, lo, hi, d, n):
        """Per-axis bilinear taps (i0, i1, w) of coordinates ``q`` and where they fall outside [lo, hi]."""
        outside = ~((q >= lo) & (q <= hi))
        f = np.clip(np.where(outside, 0.0, (q - lo) / d - 0.5), 0.0, n - 1.0)
        i0 = np.minimum(np.floor(f).astype(np.int64), max(n - 2, 0))
        return i0, np.minimum(i0 + 1, n - 1), f - i0, outside

    def velocity_on_grid(self, xs, ys, t: float):
        """``velocity(*np.meshgrid(xs, ys), t)`` for 1-D axes and a scalar time, the same numbers, separably.

        Bilinear sampling of a grid at the nodes of another grid factorises
        into an x pass (every record row at the new columns) and a y pass, so
        it costs a few operations per node instead of eight gathers (the
        oracle samples ~5e6 nodes per step: 4-8x faster there,
        ``benchmarks/oracle_kernels.py``).  The arithmetic is ``velocity``'s in the same order, so the
        result is bit-identical.  Returns ``(u, v)`` of shape (len(ys), len(xs)).
        """
        xs = np.asarray(xs, dtype=np.float64).ravel()
        ys = np.asarray(ys, dtype=np.float64).ravel()
        t = float(t)
        x0, x1, y0, y1 = self._bounds
        n_t, n_y, n_x = self.u.shape
        i0, i1, wx, out_x = self._axis_weights(xs, x0, x1, self.dx, n_x)
        j0, j1, wy, out_y = self._axis_weights(ys, y0, y1, self.dy, n_y)
        k0, k1, wt = (np.asarray(a).item() for a in self._frame_weights(np.array([t])))
        wx = wx[None, :, None]

        def xpass(k):                                         # every record row at the new columns: (n_y, nx, 2)
            frame = np.stack([self.u[k], self.v[k]], axis=-1).astype(np.float64)
            a0 = frame[:, i0] * (1 - wx)
            a0 += frame[:, i1] * wx
            return a0
        r0, r1 = xpass(k0), xpass(k1)
        u = np.empty((len(ys), len(xs)))
        v = np.empty((len(ys), len(xs)))
        outside = out_y[:, None] | out_x[None, :] | (not np.isfinite(t))
        rows = max(1, (1 << 16) // max(len(xs), 1))           # y pass in blocks of rows: no grid-sized temporaries
        for s in range(0, len(ys), rows):
            b = slice(s, s + rows)
            wb = wy[b, None, None]
            val = r0[j0[b]] * (1 - wb)
            val += r0[j1[b]] * wb
            val *= 1 - wt
            v1 = r1[j0[b]] * (1 - wb)
            v1 += r1[j1[b]] * wb
            v1 *= wt
            val += v1
            val[outside[b]] = np.nan
            u[b], v[b] = val[..., 0], val[..., 1]
        return u, v

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        shape = np.broadcast_shapes(x.shape, y.shape, np.shape(t))
        x = np.broadcast_to(x, shape).ravel()
        y = np.broadcast_to(y, shape).ravel()
        tt = np.broadcast_to(np.asarray(t, dtype=np.float64), shape).ravel()
        x0, x1, y0, y1 = self._bounds
        n_t, n_y, n_x = self.u.shape
        # fractional cell index relative to cell centres (NaN positions are outside: any cell will do)
        i0, i1, wx, out_x = self._axis_weights(x, x0, x1, self.dx, n_x)
        j0, j1, wy, out_y = self._axis_weights(y, y0, y1, self.dy, n_y)
        outside = out_x | out_y | ~np.isfinite(tt)
        k0, k1, wt = self._frame_weights(tt)
        dj = (j1 - j0) * n_x
        word, dt_ = self._uv_word, self._uv_dtype
        wx = wx[:, None]
        wy = wy[:, None]
        wt = wt[:, None]
        omx, omy = 1 - wx, 1 - wy

        def at(k):
            base = (k * n_y + j0) * n_x
            # float16/32 -> float64 is exact: the same numbers as mixed-type arithmetic, much faster
            a00, a01, a10, a11 = (np.take(word, idx).view(dt_).reshape(-1, 2).astype(np.float64)
                                  for idx in (base + i0, base + i1, base + dj + i0, base + dj + i1))
            # (1 - wy) ((1 - wx) a00 + wx a01) + wy ((1 - wx) a10 + wx a11), in place
            a00 *= omx
            a01 *= wx
            a00 += a01
            a10 *= omx
            a11 *= wx
            a10 += a11
            a00 *= omy
            a10 *= wy
            a00 += a10
            return a00
        val = at(k0)
        val *= 1 - wt
        v1 = at(k1)
        v1 *= wt
        val += v1
        val = np.asarray(val, dtype=np.float64)
        val[outside] = np.nan
        return (np.ascontiguousarray(val[:, 0]).reshape(shape), np.ascontiguousarray(val[:, 1]).reshape(shape))
