"""A route around charted land, from the chart alone: the point a policy steers at when land blocks its goal.

A boat that knows its shore from a chart can plan around it without knowing the current, as a navigation
stack's global planner does on its map: :class:`ChartRoute` finds the shortest water path (no flow: the
planner needs nothing the boat does not have) from the boat to the goal that keeps ``clearance`` m from
every dry cell of the chart and from the chart's edge, and :meth:`ChartRoute.waypoint` returns the point
to steer at: the goal itself wherever the straight line to it keeps that clearance (so in open water a
policy flies exactly as without a route), else the farthest point of the path within ``lookahead`` m that
the boat sees over clear water (:func:`~khalasi_policy.planning.astar.choose_waypoint`, the A* baseline's
rule).  :meth:`ChartRoute.plan` also returns the route's remaining length (m): the straight distance where
the goal is in sight, else boat -> its node + the tree's path length + the goal's node -> goal (the 8-connected
grid's path, a few % longer than one that cuts corners in sight), so a pace can measure the water still to cross
rather than the distance to a waypoint at most ``lookahead`` m away.

It is a pure function of (chart, position, goal): the env (``NavigationCore.observe``) and the policy node
(:class:`~khalasi_policy.pilot.Pilot`, from the ``map`` topic) compute the same waypoint from the same
raster, and nothing depends on what the boat did before.  Internally the shortest-path tree toward each
goal is computed once (Dijkstra from the goal over an 8-connected grid of ``cell`` m) and kept.

Invariants: a chart that is all water gives the goal; a boat or goal closer to land than ``clearance``
(a start beside a quay, a goal beside a cylinder) is routed from / to the nearest node that keeps it, and
its line-of-sight test is relaxed to the clearance it already has, so the route never asks for the
impossible; a goal the water does not connect to the boat gives the goal (the policy's own behaviour).
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .astar import choose_waypoint

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))    # each undirected 8-neighbour edge once


class ChartRoute:
    """Shortest clear-water paths on one chart (a :class:`khalasi_flow_sim.Chart`); see the module docstring."""

    def __init__(self, chart, clearance: float, cell: float = 2.0, max_trees: int = 64):
        if not clearance > 0 or not cell > 0:
            raise ValueError(f"route clearance and cell must be positive, got {clearance}, {cell}")
        self.clearance = float(clearance)
        self.cell = float(cell)
        self.max_trees = int(max_trees)
        self._chart = chart
        water = np.asarray(chart.water, dtype=bool)
        self._res = float(chart.resolution)
        self._origin = (float(chart.origin[0]), float(chart.origin[1]))
        # distance (m) from each chart cell's centre to the nearest dry cell's, the chart's edge counting as dry
        self._dry_dist = distance_transform_edt(np.pad(water, 1, constant_values=False))[1:-1, 1:-1] * self._res
        self.all_water = bool(water.all())
        h, w = water.shape
        nx = max(1, int(np.floor(w * self._res / self.cell)))
        ny = max(1, int(np.floor(h * self._res / self.cell)))
        xs = self._origin[0] + (np.arange(nx) + 0.5) * self.cell
        ys = self._origin[1] + (np.arange(ny) + 0.5) * self.cell
        X, Y = np.meshgrid(xs, ys)
        self._nodes = np.stack([X.ravel(), Y.ravel()], -1)           # node k = row * nx + column
        self._shape = (ny, nx)
        ok = (self.clear_at(X, Y) > self.clearance).ravel()        # nodes that keep the clearance
        self._ok = ok
        self._usable = np.flatnonzero(ok)
        src, dst, length = [], [], []
        idx = np.arange(nx * ny).reshape(ny, nx)
        for di, dj in _NEIGHBOURS:
            a = idx[:ny - di, max(0, -dj):nx - max(0, dj)].ravel()      # node a and its neighbour b
            b = idx[di:, max(0, dj):nx - max(0, -dj)].ravel()
            keep = ok[a] & ok[b]
            src.append(a[keep])
            dst.append(b[keep])
            length.append(np.full(keep.sum(), self.cell * np.hypot(di, dj)))
        src, dst, length = np.concatenate(src), np.concatenate(dst), np.concatenate(length)
        self._graph = csr_matrix((length, (src, dst)), shape=(nx * ny, nx * ny))
        self._trees: dict[int, tuple[np.ndarray, np.ndarray]] = {}        # goal node -> (lengths, predecessors)

    # ---- the chart ----------------------------------------------------------------------------------
    def clear_at(self, x, y) -> np.ndarray:
        """Distance (m) from (x, y) to the nearest dry cell by its chart cell (0 off the chart)."""
        i, j, ok = self._chart.cells(x, y)
        out = np.zeros(i.shape)
        out[ok] = self._dry_dist[i[ok], j[ok]]
        return out

    def line_clear(self, x0, y0, x1, y1, need: float) -> bool:
        """Whether every point of the segment, sampled every half cell, keeps ``need`` m from land."""
        d = float(np.hypot(x1 - x0, y1 - y0))
        a = np.linspace(0.0, 1.0, max(2, int(np.ceil(d / (0.5 * self._res))) + 1))
        return bool(np.all(self.clear_at(x0 + a * (x1 - x0), y0 + a * (y1 - y0)) >= need))

    # ---- the route ----------------------------------------------------------------------------------
    def _nearest_usable(self, x: float, y: float) -> int:
        if len(self._usable) == 0:
            return -1
        p = self._nodes[self._usable]
        return int(self._usable[np.argmin((p[:, 0] - x) ** 2 + (p[:, 1] - y) ** 2)])

    def _node(self, x: float, y: float) -> int:
        ny, nx = self._shape
        j = int(np.floor((x - self._origin[0]) / self.cell))
        i = int(np.floor((y - self._origin[1]) / self.cell))
        if 0 <= i < ny and 0 <= j < nx and self._ok[i * nx + j]:
            return i * nx + j
        return self._nearest_usable(x, y)

    def _tree(self, goal_node: int) -> tuple[np.ndarray, np.ndarray]:
        """(path length (m) to ``goal_node``, predecessor toward it) of every node; inf / -9999 unreachable."""
        tree = self._trees.get(goal_node)
        if tree is None:
            if len(self._trees) >= self.max_trees:
                self._trees.pop(next(iter(self._trees)))
            tree = dijkstra(self._graph, directed=False, indices=goal_node, return_predecessors=True)
            self._trees[goal_node] = tree
        return tree

    def waypoint(self, x: float, y: float, gx: float, gy: float, lookahead: float) -> tuple[float, float]:
        """The point (m) a boat at (x, y) bound for (gx, gy) steers at (the module docstring's rule)."""
        wx, wy, _ = self.plan(x, y, gx, gy, lookahead)
        return wx, wy

    def plan(self, x: float, y: float, gx: float, gy: float, lookahead: float) -> tuple[float, float, float]:
        """(waypoint x, y (m), the route's remaining length (m)) for a boat at (x, y) bound for (gx, gy).

        The length is the straight distance wherever the waypoint is the goal (in sight, all water, or no
        water connecting them), so it is never below it and equals it in open water."""
        x, y, gx, gy = float(x), float(y), float(gx), float(gy)
        straight = float(np.hypot(gx - x, gy - y))
        if self.all_water:
            return gx, gy, straight
        c_here = float(self.clear_at(x, y))
        need = min(self.clearance, c_here, float(self.clear_at(gx, gy)))
        if self.line_clear(x, y, gx, gy, need):
            return gx, gy, straight
        start, goal = self._node(x, y), self._node(gx, gy)
        if start < 0 or goal < 0:
            return gx, gy, straight
        length, pred = self._tree(goal)
        if start != goal and pred[start] < 0:
            return gx, gy, straight                                        # not connected by clear water
        remaining = max(straight, float(np.hypot(*(self._nodes[start] - (x, y)))) + float(length[start])
                        + float(np.hypot(*(self._nodes[goal] - (gx, gy)))))
        pts, k = [], start
        while k != goal:                                       # the path's next nodes, to the first past lookahead
            k = int(pred[k])
            pts.append(self._nodes[k])
            if np.hypot(*(self._nodes[k] - (x, y))) > lookahead:
                break
        if k == goal:
            pts.append(np.array([gx, gy]))
        leg_need = min(self.clearance, c_here)
        i = choose_waypoint((x, y), np.asarray(pts), lookahead,
                            in_water=lambda xs, ys: self.clear_at(xs, ys) >= leg_need, step=0.5 * self._res)
        return float(pts[i][0]), float(pts[i][1]), remaining


def route_plans(routes, x, y, goal, lookahead: float) -> tuple[np.ndarray, np.ndarray]:
    """(B, 2) waypoints and (B,) remaining route lengths (m) for a batch: ``routes`` a sequence of
    :class:`ChartRoute` or None (no chart: the goal and the straight distance to it)."""
    out = np.array(goal, dtype=np.float64, copy=True).reshape(-1, 2)
    x, y = np.asarray(x, dtype=np.float64).reshape(-1), np.asarray(y, dtype=np.float64).reshape(-1)
    remaining = np.hypot(out[:, 0] - x, out[:, 1] - y)
    for b, r in enumerate(routes):
        if r is not None:
            out[b, 0], out[b, 1], remaining[b] = r.plan(x[b], y[b], out[b, 0], out[b, 1], lookahead)
    return out, remaining


__all__ = ["ChartRoute", "route_plans"]
