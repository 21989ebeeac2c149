"""Reading the value function between nodes: bilinear, Catmull-Rom and monotone Catmull-Rom, and the lookup
of an arrival point (0 in the goal ball, the stopping cost outside the bounds)."""
from __future__ import annotations

import numpy as np
import torch


def bilinear(grid, xs, ys, x, y):
    """Bilinear interpolation of ``grid[j, i]`` at (x, y) on the node axes; NaN outside the axes."""
    nxn, nyn = len(xs), len(ys)
    hx = xs[1] - xs[0]
    hy = ys[1] - ys[0]
    fi = (x - xs[0]) / hx
    fj = (y - ys[0]) / hy
    outside = (fi < -1e-9) | (fi > nxn - 1 + 1e-9) | (fj < -1e-9) | (fj > nyn - 1 + 1e-9) | ~np.isfinite(fi + fj)
    fi = np.clip(np.nan_to_num(fi), 0.0, nxn - 1.0)
    fj = np.clip(np.nan_to_num(fj), 0.0, nyn - 1.0)
    i0 = np.minimum(fi.astype(np.int64), nxn - 2)
    j0 = np.minimum(fj.astype(np.int64), nyn - 2)
    ax = fi - i0
    ay = fj - j0
    v = ((1 - ay) * ((1 - ax) * grid[j0, i0] + ax * grid[j0, i0 + 1])
         + ay * ((1 - ax) * grid[j0 + 1, i0] + ax * grid[j0 + 1, i0 + 1]))
    return np.where(outside, np.nan, v)


def shortfall(x, y, goal, goal_radius, penalty):
    """The relaxation's stopping cost: ``penalty`` N s per metre still to go to the goal ball."""
    return penalty * np.maximum(np.hypot(x - goal[0], y - goal[1]) - goal_radius, 0.0)


def catmull_rom_weights(t):
    """The four Catmull-Rom (Keys a = -1/2) weights for fractional offset t in [0, 1]."""
    t2, t3 = t * t, t * t * t
    return (0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2))


def with_ghost_nodes(grid):
    """``grid`` (torch, 2-D) with one ghost node on every side, extrapolated linearly."""
    g = torch.cat([2 * grid[:, :1] - grid[:, 1:2], grid, 2 * grid[:, -1:] - grid[:, -2:-1]], dim=1)
    return torch.cat([2 * g[:1] - g[1:2], g, 2 * g[-1:] - g[-2:-1]], dim=0)


def catmull_rom(grid, fi, fj, monotone: bool = False, chunk: int = 1 << 15, padded=None):
    """Catmull-Rom interpolation of ``grid[j, i]`` (torch, 2-D) at fractional node indices (fi, fj).

    Third-order accurate and exact for quadratics in the interior, unlike
    torch's bicubic ``grid_sample`` (a = -0.75, which is not even exact for a
    linear function).  The taps beyond the edge
    are ghost nodes extrapolated linearly, so a linear function stays exact up
    to the border; points outside the grid are clamped onto it (the caller
    corrects them).  ``monotone`` clips the result to the range of the
    cell's four nodes.  Points go ``chunk`` at a time so the temporaries stay
    in cache (bit-identical to one whole-array pass, and faster on large
    arrays: ``benchmarks/oracle_kernels.py`` times both).  ``padded`` is
    ``with_ghost_nodes(grid)`` when the caller has it (many calls, one grid).
    """
    ny, nx = grid.shape
    flat = (with_ghost_nodes(grid) if padded is None else padded).reshape(-1)
    stride = nx + 2
    shape = fi.shape
    fi, fj = fi.reshape(-1), fj.reshape(-1)
    out = torch.empty_like(fi)
    for s in range(0, fi.numel(), chunk):
        ci = fi[s:s + chunk].clamp(0.0, nx - 1.0)
        cj = fj[s:s + chunk].clamp(0.0, ny - 1.0)
        i0 = ci.floor().clamp(max=nx - 2)
        j0 = cj.floor().clamp(max=ny - 2)
        wx = catmull_rom_weights(ci - i0)
        wy = catmull_rom_weights(cj - j0)
        i0, j0 = i0.long(), j0.long()       # tap k of node i0 is padded column i0 + k (k = 0..3)
        o = out[s:s + chunk]
        o.zero_()
        lo = hi = None
        for b in range(4):
            row = (j0 + b) * stride + i0
            t1, t2 = flat[row + 1], flat[row + 2]
            o += wy[b] * (wx[0] * flat[row] + wx[1] * t1 + wx[2] * t2 + wx[3] * flat[row + 3])
            if monotone and b in (1, 2):    # taps (1, 1)..(2, 2) are the cell's four nodes
                lo = torch.minimum(t1, t2) if lo is None else torch.minimum(lo, torch.minimum(t1, t2))
                hi = torch.maximum(t1, t2) if hi is None else torch.maximum(hi, torch.maximum(t1, t2))
        if monotone:
            torch.minimum(torch.maximum(o, lo, out=o), hi, out=o)
    return out.reshape(shape)


def interpolate(grid, xs, ys, x, y, mode: str = "bilinear"):
    """``grid[j, i]`` at (x, y) on the node axes, bilinear or (monotone) Catmull-Rom; NaN outside the axes."""
    if mode == "bilinear":
        return bilinear(grid, xs, ys, x, y)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    fi = (x - xs[0]) / (xs[1] - xs[0])
    fj = (y - ys[0]) / (ys[1] - ys[0])
    outside = ((fi < -1e-9) | (fi > len(xs) - 1 + 1e-9) | (fj < -1e-9) | (fj > len(ys) - 1 + 1e-9)
               | ~np.isfinite(fi + fj))
    v = catmull_rom(torch.as_tensor(np.asarray(grid), dtype=torch.float64),
                     torch.as_tensor(np.nan_to_num(fi), dtype=torch.float64),
                     torch.as_tensor(np.nan_to_num(fj), dtype=torch.float64), mode == "monotone").numpy()
    return np.where(outside, np.nan, v)


def lookup(V, xs, ys, x, y, goal, goal_radius, penalty, mode: str = "bilinear"):
    """V at arrival points: 0 in the goal ball, the stopping cost outside the bounds, else interpolated."""
    v = interpolate(V, xs, ys, x, y, mode)
    v = np.where(np.isnan(v), shortfall(x, y, goal, goal_radius, penalty), v)
    return np.where(np.hypot(x - goal[0], y - goal[1]) < goal_radius, 0.0, v)


def taps(frac: float, mode: str):
    """Tap offsets (from the floor node) and weights of the 1-D interpolation at fractional offset ``frac``."""
    if mode == "bilinear":
        return (0, 1), (1.0 - frac, frac)
    return (-1, 0, 1, 2), tuple(float(w) for w in catmull_rom_weights(frac))
