"""Fused numba kernels of the oracle's DP step (the direct update and the split scheme, :mod:`.split`).

The split step ``V_m(x) = G(x + w(x) tau)``, ``G(p) = min_a [c_a + V_{m+1}(p + u_a tau)]``
as a chain of torch passes over the whole grid (one pass per tap, action and
clamp) is bound by memory traffic.  Here each kernel does one node's whole sum
in registers, tiles or rows in parallel (``numba.prange``).  They compute what
the torch passes compute: ``G`` in float32, the reads and the direct update
from float64 positions, all float32 out; ``benchmarks/oracle_kernels.py``
times them against the torch versions side by side and
``tests/test_baselines.py`` checks them against the plain gathers of
:func:`.interpolation.catmull_rom`.

Interpolation modes: 0 bilinear, 1 Catmull-Rom, 2 monotone Catmull-Rom (clipped
to the range of the cell's four nodes).  Grids are ghost-padded by one node
(:func:`.interpolation.with_ghost_nodes`), so node (j, i) sits at
``padded[j + 1, i + 1]`` and the four taps of a read from node i0 are padded columns i0 .. i0 + 3.
"""
from __future__ import annotations

import os

import numba
import numpy as np

# numba's own thread pool, not OpenMP: its OpenMP layer shares torch's libgomp, where
# numba.set_num_threads(n) also sets torch's thread count, and a process forked after
# that (scripts/converge_oracle.py's workers) hangs in libgomp's barrier.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

BILINEAR, CATMULL_ROM, MONOTONE = 0, 1, 2
MODES = {"bilinear": BILINEAR, "bicubic": CATMULL_ROM, "monotone": MONOTONE}


@numba.njit(inline="always")
def _weights(t, mode):
    """The four tap weights at fractional offset t in [0, 1] (bilinear: the middle two)."""
    if mode == BILINEAR:
        return 0.0, 1.0 - t, t, 0.0
    t2 = t * t
    t3 = t2 * t
    return (0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2))


@numba.njit(inline="always")
def _read(padded, fi, fj, nx, ny, mode):
    """``grid`` at fractional node indices (fi, fj), clamped onto the grid, from its ghost-padded copy."""
    fi = min(max(fi, 0.0), nx - 1.0)
    fj = min(max(fj, 0.0), ny - 1.0)
    i0 = min(int(np.floor(fi)), nx - 2)
    j0 = min(int(np.floor(fj)), ny - 2)
    x0, x1, x2, x3 = _weights(fi - i0, mode)
    y0, y1, y2, y3 = _weights(fj - j0, mode)
    r0, r1, r2, r3 = padded[j0], padded[j0 + 1], padded[j0 + 2], padded[j0 + 3]
    v = (y0 * (x0 * r0[i0] + x1 * r0[i0 + 1] + x2 * r0[i0 + 2] + x3 * r0[i0 + 3])
         + y1 * (x0 * r1[i0] + x1 * r1[i0 + 1] + x2 * r1[i0 + 2] + x3 * r1[i0 + 3])
         + y2 * (x0 * r2[i0] + x1 * r2[i0 + 1] + x2 * r2[i0 + 2] + x3 * r2[i0 + 3])
         + y3 * (x0 * r3[i0] + x1 * r3[i0 + 1] + x2 * r3[i0 + 2] + x3 * r3[i0 + 3]))
    if mode == MONOTONE:
        a, b, c, d = r1[i0 + 1], r1[i0 + 2], r2[i0 + 1], r2[i0 + 2]     # the cell's four nodes
        lo = min(min(a, b), min(c, d))
        hi = max(max(a, b), max(c, d))
        v = min(max(v, lo), hi)
    return v


@numba.njit(parallel=True, cache=True)
def stencil_min(pad, P, ny, nx, i0, j0, wx, wy, cost, order, monotone, block, tile):
    """``G`` on the ``ny x nx`` nodes from ``pad`` (``V_{m+1}`` with node (j, i) at ``pad[j + P, i + P]``).

    Action ``a`` reads at the fixed offset (``i0[a]`` + taps -1..2 weighted
    ``wx[a]``, ``j0[a]`` + taps weighted ``wy[a]``), clipped to its cell's
    range when ``monotone``, floored at 0, plus ``cost[a]``.  The grid goes in
    tiles of ``block`` rows x ``tile`` columns (in parallel), so a tile's
    working set stays in cache; actions go in ``order`` (grouped by x
    stencil), so a tile's rows share one x pass per stencil.  Arithmetic in
    ``wx``'s dtype.
    """
    G = np.empty((ny, nx), dtype=np.float32)
    nrb = (ny + block - 1) // block
    ncb = (nx + tile - 1) // tile
    A = len(order)
    for task in numba.prange(nrb * ncb):
        r0 = (task // ncb) * block
        c0 = (task % ncb) * tile
        rows = min(r0 + block, ny) - r0
        cols = min(c0 + tile, nx) - c0
        t = np.empty((rows + 2 * P, cols), dtype=wx.dtype)  # x pass of node rows r0 - P .. r0 + rows + P - 1
        g = np.full((rows, cols), np.inf, dtype=wx.dtype)
        last = -1
        for q in range(A):
            a = order[q]
            ci = P + i0[a] - 1 + c0
            if last < 0 or i0[a] != i0[last] or wx[a, 0] != wx[last, 0] or wx[a, 1] != wx[last, 1] \
                    or wx[a, 2] != wx[last, 2] or wx[a, 3] != wx[last, 3]:
                w0, w1, w2, w3 = wx[a, 0], wx[a, 1], wx[a, 2], wx[a, 3]
                for r in range(rows + 2 * P):
                    src = pad[r0 + r]
                    tr = t[r]
                    for i in range(cols):
                        tr[i] = w0 * src[ci + i] + w1 * src[ci + i + 1] + w2 * src[ci + i + 2] + w3 * src[ci + i + 3]
            last = a
            v0, v1, v2, v3 = wy[a, 0], wy[a, 1], wy[a, 2], wy[a, 3]
            rj = P + j0[a] - 1
            c = cost[a]
            zero = c - c                                      # 0 in the arithmetic's dtype
            for r in range(rows):
                t0, t1, t2, t3 = t[r + rj], t[r + rj + 1], t[r + rj + 2], t[r + rj + 3]
                gr = g[r]
                if monotone:
                    low, high = pad[r0 + r + rj + 1], pad[r0 + r + rj + 2]     # the cell's two node rows
                    for i in range(cols):
                        v = v0 * t0[i] + v1 * t1[i] + v2 * t2[i] + v3 * t3[i]
                        p, p1 = low[ci + i + 1], low[ci + i + 2]
                        s, s1 = high[ci + i + 1], high[ci + i + 2]
                        lo = min(min(p, p1), min(s, s1))
                        hi = max(max(p, p1), max(s, s1))
                        v = max(min(max(v, lo), hi), zero) + c
                        gr[i] = min(gr[i], v)
                else:
                    for i in range(cols):
                        v = max(v0 * t0[i] + v1 * t1[i] + v2 * t2[i] + v3 * t3[i], zero) + c
                        gr[i] = min(gr[i], v)
        for r in range(rows):
            for i in range(cols):
                G[r0 + r, c0 + i] = g[r, i]
    return G


@numba.njit(parallel=True, cache=True)
def read_shifted(G_padded, ny, nx, sx, sy, mode):
    """``max(G(node + (sx, sy)), 0)`` at every node, the shift in node units (flat, per node), flat float32."""
    out = np.empty(ny * nx, dtype=np.float32)
    for j in numba.prange(ny):
        for i in range(nx):
            n = j * nx + i
            out[n] = max(_read(G_padded, i + sx[n], j + sy[n], nx, ny, mode), 0.0)
    return out


@numba.njit(parallel=True, cache=True)
def direct_update(V_padded, nodes, ny, nx, x0, y0, hx, hy, x1, y1, ux, uy, cost, wu, wv, tau,
                  gx, gy, radius, penalty, mode):
    """``min_a [cost_a + V(x + (u_a + w(x)) tau)]`` at the flat ``nodes``; ``wu, wv`` the flow there.

    An arrival point in the goal ball reads 0, one outside the bounds the
    stopping cost ``penalty`` N s per metre to the ball; else ``V`` is read by
    ``mode`` (floored at 0).
    """
    out = np.empty(len(nodes), dtype=np.float32)
    A = len(cost)
    for k in numba.prange(len(nodes)):
        n = nodes[k]
        j, i = n // nx, n % nx
        px0, py0 = x0 + i * hx, y0 + j * hy
        best = np.inf
        for a in range(A):
            px = px0 + (ux[a] + wu[k]) * tau
            py = py0 + (uy[a] + wv[k]) * tau
            d = np.hypot(px - gx, py - gy)
            if d < radius:
                val = 0.0
            elif px < x0 or px > x1 or py < y0 or py > y1:
                val = penalty * max(d - radius, 0.0)
            else:
                val = max(_read(V_padded, (px - x0) / hx, (py - y0) / hy, nx, ny, mode), 0.0)
            best = min(best, cost[a] + val)
        out[k] = best
    return out
