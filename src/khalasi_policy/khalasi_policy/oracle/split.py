"""One backward step of the oracle's DP: the direct update and the split scheme (:class:`SplitSweep`)."""
from __future__ import annotations

import numpy as np
import torch

from . import kernels
from .interpolation import taps, with_ghost_nodes


def direct_update(V, nodes, wu, wv, tau, xs, ys, ux, uy, step_cost, goal, goal_radius, penalty, mode):
    """``min_a [c_a + V(x + (u_a + w(x)) tau)]`` at the flat ``nodes`` of the (xs, ys) grid: the DP's step.

    Every action's arrival point is read from ``V`` (2-D tensor) by ``mode``;
    one in the goal ball reads 0, one outside the bounds the stopping cost
    ``penalty`` N s per metre to the ball.  ``wu, wv``: the flow at those nodes.
    A fused numba kernel (``kernels.direct_update``, on every core);
    returns a float32 tensor.
    """
    out = kernels.direct_update(
        with_ghost_nodes(V).numpy(), np.ascontiguousarray(np.asarray(nodes, dtype=np.int64)), len(ys), len(xs),
        float(xs[0]), float(ys[0]), float(xs[1] - xs[0]), float(ys[1] - ys[0]), float(xs[-1]), float(ys[-1]),
        np.asarray(ux, dtype=np.float64), np.asarray(uy, dtype=np.float64), np.asarray(step_cost, dtype=np.float64),
        np.ascontiguousarray(wu, dtype=np.float64), np.ascontiguousarray(wv, dtype=np.float64), float(tau),
        float(goal[0]), float(goal[1]), float(goal_radius), float(penalty), kernels.MODES[mode])
    return torch.from_numpy(out)


class SplitSweep:
    """One backward step of the split scheme (``OracleConfig.scheme="split"``), see :func:`solve_oracle`.

    The step ``V_m(x) = min_a [c_a + V_{m+1}(x + (u_a + w(x)) tau)]`` is
    ``G(x + w(x) tau)`` with ``G(p) = min_a [c_a + V_{m+1}(p + u_a tau)]``.
    On the nodes each action's arrival points ``p + u_a tau`` sit at one fixed
    fractional offset, so ``G`` is a fixed separable stencil per action (no
    gathers); then one interpolation of ``G`` per node at ``x + w(x) tau``
    replaces the direct scheme's one per node and action.  Exact in the
    continuum (only where the interpolation sits differs), about an order of
    magnitude faster per step.

    ``G`` jumps where an arrival point crosses the bounds, the goal ball's edge
    or a dry node, and the nodes whose read of ``G`` could touch such a jump
    (:meth:`band`) take the direct update (:func:`direct_update`) instead.  So ``G``
    is only needed where every arrival point is in the bounds, wet and on one
    side of the ball, and there it is the plain stencil: no arrival-point
    corrections.  The three parts run as fused numba kernels
    (:mod:`.kernels`; ``benchmarks/oracle_kernels.py`` times them against
    the torch passes they replaced).
    """

    tile = (128, 1024)    # G's tiles (rows, columns): small enough to stay in cache, faster than whole-row strips

    def __init__(self, xs, ys, ux, uy, step_cost, tau, goal, goal_radius, mode):
        self.xs, self.ys = xs, ys
        self.hx, self.hy = float(xs[1] - xs[0]), float(ys[1] - ys[0])
        self.nx, self.ny = len(xs), len(ys)                  # nodes
        self.mode = mode
        self.goal, self.goal_radius = goal, goal_radius
        self.cost = np.asarray(step_cost, dtype=np.float64)
        dx, dy = ux * tau / self.hx, uy * tau / self.hy        # arrival offsets in node units
        A = len(ux)
        self.i0, self.j0 = np.zeros(A, dtype=np.int64), np.zeros(A, dtype=np.int64)
        self.wx, self.wy = np.zeros((A, 4)), np.zeros((A, 4))  # weights of taps -1, 0, 1, 2 from the floor node
        for a in range(A):
            self.i0[a], self.j0[a] = int(np.floor(dx[a] + 1e-12)), int(np.floor(dy[a] + 1e-12))
            for w, (offs, ws) in ((self.wx[a], taps(max(dx[a] - self.i0[a], 0.0), mode)),
                                  (self.wy[a], taps(max(dy[a] - self.j0[a], 0.0), mode))):
                for o, wt in zip(offs, ws):
                    w[o + 1] = wt
        self.action_reach = int(np.ceil(max(np.max(np.abs(dx)), np.max(np.abs(dy)))))   # nodes
        # actions sharing an x stencil run one after another and share its x pass
        self.order = np.array(sorted(range(A), key=lambda a: (self.i0[a], *self.wx[a], self.j0[a], a)), dtype=np.int64)
        self.reach = self.action_reach + 3                    # with the stencil's taps
        self._rings = {}
        self._band_key, self._band = None, None

    def _shift(self, wu, wv, tau) -> float:
        """The flow's largest displacement in one step, in nodes."""
        return max(float(np.max(np.abs(wu))) * tau / self.hx, float(np.max(np.abs(wv))) * tau / self.hy)

    def band(self, dry, wu, wv, tau):
        """Flat indices of the nodes the direct update must take: near the bounds, the goal ball and dry nodes.

        ``G`` jumps where an arrival point crosses the bounds (the stopping
        cost against ``V``), the ball's edge (0 against ``V``) or a dry node
        (the stopping cost held there), and reading a jump between nodes mixes
        its two sides: measured, that leaks the stopping cost's low side
        inward until the value collapses.  So every node whose ``G`` stencil
        could reach a node whose own stencil straddles one is updated
        directly; away from them ``G`` is read only where it is as smooth as
        ``V``.  ``dry`` should hold the nodes dry at this step or the next
        (``V_{m+1}`` holds the stopping cost at the next step's dry nodes).
        """
        B = int(np.ceil(self._shift(wu, wv, tau))) + self.action_reach + 4   # G's stencil, the actions, V's
        key = (B, dry.tobytes())
        if self._band_key == key:
            return self._band
        ny, nx = self.ny, self.nx
        if B not in self._rings:                               # the bounds and the ball's edge, per width
            near = np.zeros((ny, nx), dtype=bool)
            near[:B, :] = near[-B:, :] = True
            near[:, :B] = near[:, -B:] = True
            X, Y = np.meshgrid(self.xs, self.ys)
            near |= np.abs(np.hypot(X - self.goal[0], Y - self.goal[1]) - self.goal_radius) <= B * max(self.hx, self.hy)
            self._rings = {B: near}                            # the width changes slowly: keep one
        near = self._rings[B].copy()
        d2 = dry.reshape(ny, nx)
        if d2.any():                                           # dilate the dry mask by B nodes, on its bounding box
            rows, cols = np.flatnonzero(d2.any(axis=1)), np.flatnonzero(d2.any(axis=0))
            r0, r1 = max(rows[0] - B, 0), min(rows[-1] + B + 1, ny)
            c0, c1 = max(cols[0] - B, 0), min(cols[-1] + B + 1, nx)
            box = torch.as_tensor(d2[r0:r1, c0:c1], dtype=torch.float32)[None, None]
            grown = torch.nn.functional.max_pool2d(box, 2 * B + 1, stride=1, padding=B)[0, 0]
            near[r0:r1, c0:c1] |= (grown > 0).numpy()
        self._band = torch.as_tensor(np.flatnonzero(near.ravel()))
        self._band_key = key
        return self._band

    def step(self, nxt_v, wu, wv, tau):
        """``V_m`` on the nodes (flat float32 tensor) from ``V_{m+1}`` (2-D tensor) and the flow at the nodes.

        Valid away from :meth:`band`; the caller overwrites the band.
        """
        k = kernels
        ny, nx, P = self.ny, self.nx, self.reach
        pad = torch.nn.functional.pad(with_ghost_nodes(nxt_v), (P - 1,) * 4).numpy()   # node (j, i) at [j + P, i + P]
        f32 = np.float32                                    # V's own precision, as the torch passes had
        G = k.stencil_min(pad, P, ny, nx, self.i0, self.j0, self.wx.astype(f32), self.wy.astype(f32),
                          self.cost.astype(f32), self.order, self.mode == "monotone", *self.tile)
        # V_m(x) = G(x + w(x) tau); away from the band the read stays inside the grid
        Gp = with_ghost_nodes(torch.from_numpy(G)).numpy()
        out = k.read_shifted(Gp, ny, nx, np.ascontiguousarray(wu * (tau / self.hx)),
                             np.ascontiguousarray(wv * (tau / self.hy)), k.MODES[self.mode])
        return torch.from_numpy(out)
