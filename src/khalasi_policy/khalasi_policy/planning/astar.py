"""The A* graph planner (the paper's "graph based" baseline).

:class:`GridGraph`: an 8-connected graph of cell-centre nodes over the whole
domain (default 5 m cells: 60 x 20 nodes, 9 152 directed edges for the
300 m x 100 m cylinder channel; the flow grid is 1 m).  Each step the edge
weights are recomputed from the flow at the edge midpoints *at the current
time* (the paper: "after each step, the flow values and edge weights are
updated") as the energy of :mod:`khalasi_policy.planning` (``c_s s L / g``), the cheapest over the through-water speed
levels (default 0.3, 0.6, 0.9 and 1.2 m/s, so the planner slows down where the
current helps and speeds up against it; ``speeds=(0.6,)`` is the classical
constant-speed planner), edges through dry cells or against a current too
strong to stem are removed (infinite cost), and the path from the node
nearest the vessel to the node nearest the goal is replanned with A* and the
Euclidean heuristic scaled by the cheapest cost per metre of any edge at that
time (admissible and consistent).  ``method="dijkstra"`` finds the same optimal
path with ``scipy.sparse.csgraph`` (C, for speed); ``benchmarks/baselines.py``
measures both.

Path following: the waypoint is the first path node at least ``lookahead``
metres away (the goal itself near the end); with ``line_of_sight`` it backs off
along the path to the farthest such node whose straight leg from the vessel is
water throughout (sampled every ``los_step`` m on the true flow), so the
vessel does not cut a coastline's corner between the graph's samples (off by
default: the paper's baseline has no obstacles; the generalisation benchmark's
feasibility reference, ``astar_los``, has it on).  With ``clearance`` > 0 the
path also leaves out the nodes within that distance of land (:class:`Clearance`)
and the leg's corridor that wide either side must be water; ``astar_los`` uses
2 m.  The desired ground velocity points at it, the desired water velocity is
that minus the true flow at the vessel (the crab solution above), and :func:`track_water_velocity` turns the vessel
to the water velocity's heading and sets the thrust sum to ``c_s s``.
"""
from __future__ import annotations

import heapq
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from khalasi_flow_sim.field import inside, is_water
from khalasi_thrusters import VesselParams

from .legs import crab_water_velocity
from .tracker import active_slots, track_water_velocity


_OFFSETS = ((1, 0), (0, 1), (1, 1), (1, -1))   # undirected 8-neighbourhood


class GridGraph:
    """8-connected graph of cell-centre nodes over ``bounds`` (see module docstring).

    Node ``j * nx + i`` sits at ``(x0 + (i + 0.5) hx, y0 + (j + 0.5) hy)``.
    ``sample_x, sample_y`` are the points where a replan samples the flow: the
    undirected edges' midpoints followed by the nodes.  Directed edges are
    sorted by source (``indptr`` is the CSR row pointer).
    """

    def __init__(self, bounds, cell: float = 5.0):
        x0, x1, y0, y1 = (float(b) for b in bounds)
        if not cell > 0:
            raise ValueError(f"cell must be > 0, got {cell}")
        self.bounds = (x0, x1, y0, y1)
        self.nx = max(2, int(round((x1 - x0) / cell)))
        self.ny = max(2, int(round((y1 - y0) / cell)))
        self.hx = (x1 - x0) / self.nx
        self.hy = (y1 - y0) / self.ny
        jj, ii = np.mgrid[0:self.ny, 0:self.nx]
        self.node_x = (x0 + (ii.ravel() + 0.5) * self.hx)
        self.node_y = (y0 + (jj.ravel() + 0.5) * self.hy)
        self.n_nodes = self.nx * self.ny
        ua, ub = [], []
        for di, dj in _OFFSETS:
            i2, j2 = ii + di, jj + dj
            ok = (i2 >= 0) & (i2 < self.nx) & (j2 >= 0) & (j2 < self.ny)
            ua.append((jj * self.nx + ii)[ok])
            ub.append((j2 * self.nx + i2)[ok])
        ua = np.concatenate(ua)
        ub = np.concatenate(ub)
        self.n_undirected = len(ua)
        src = np.concatenate([ua, ub])
        dst = np.concatenate([ub, ua])
        mid = np.concatenate([np.arange(len(ua)), np.arange(len(ua))])
        order = np.argsort(src, kind="stable")
        self.src, self.dst, self.mid = src[order], dst[order], mid[order]
        self.indptr = np.searchsorted(self.src, np.arange(self.n_nodes + 1))
        dx = self.node_x[self.dst] - self.node_x[self.src]
        dy = self.node_y[self.dst] - self.node_y[self.src]
        self.length = np.hypot(dx, dy)
        self.ex, self.ey = dx / self.length, dy / self.length
        mx = 0.5 * (self.node_x[ua] + self.node_x[ub])
        my = 0.5 * (self.node_y[ua] + self.node_y[ub])
        self.sample_x = np.concatenate([mx, self.node_x])
        self.sample_y = np.concatenate([my, self.node_y])
        self._dst_list = self.dst.tolist()
        self._indptr_list = self.indptr.tolist()

    @property
    def n_edges(self) -> int:
        return len(self.src)

    def node_of(self, x, y) -> np.ndarray:
        """Index of the node nearest to (x, y) (clipped into the grid)."""
        x0, _, y0, _ = self.bounds
        i = np.clip(np.floor((np.asarray(x) - x0) / self.hx), 0, self.nx - 1).astype(np.int64)
        j = np.clip(np.floor((np.asarray(y) - y0) / self.hy), 0, self.ny - 1).astype(np.int64)
        return j * self.nx + i

    def nearest_wet_node(self, x, y, wet) -> int:
        """The node nearest to (x, y) among ``wet`` nodes (-1 if none)."""
        n = int(self.node_of(x, y))
        if wet[n]:
            return n
        d = np.hypot(self.node_x - x, self.node_y - y)
        d[~wet] = np.inf
        k = int(np.argmin(d))
        return k if np.isfinite(d[k]) else -1

    def ring(self, nodes, clearance: float) -> tuple[np.ndarray, np.ndarray]:
        """(8, len(nodes)) x and y of the eight points ``clearance`` m around each of ``nodes``."""
        ang = (np.arange(8) * np.pi / 4)[:, None]
        nodes = np.asarray(nodes, dtype=np.int64)
        return (self.node_x[nodes][None, :] + clearance * np.cos(ang),
                self.node_y[nodes][None, :] + clearance * np.sin(ang))

    def edge_costs(self, u, v, speeds, params: VesselParams = VesselParams(), usable=None):
        """Edge energies from the flow sampled at ``sample_x, sample_y``.

        ``u, v``: (..., n_undirected + n_nodes); ``usable`` an optional (n_nodes,) mask of
        nodes the path may use (:meth:`Clearance.usable`).  Returns ``(cost, level, wet)``:
        cost (..., n_edges) in N s (inf = no edge), the index of the cheapest
        speed level per edge, and the wet-node mask (..., n_nodes).
        """
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        m = self.n_undirected
        wu, wv = u[..., :m][..., self.mid], v[..., :m][..., self.mid]
        wet = np.isfinite(u[..., m:]) & np.isfinite(v[..., m:])
        if usable is not None:
            wet = wet & usable
        # leg_energy for every level, sharing the along/across decomposition of the current
        w_par = wu * self.ex + wv * self.ey
        w_perp2 = np.maximum(wu * wu + wv * wv - w_par * w_par, 0.0)
        per_m = np.full(w_par.shape, np.inf)         # cheapest N s per metre over the levels
        level = np.zeros(w_par.shape, dtype=np.int64)
        with np.errstate(invalid="ignore", divide="ignore"):
            for k, sp in enumerate(speeds):
                disc = sp * sp - w_perp2
                g = w_par + np.sqrt(np.maximum(disc, 0.0))
                c = np.where((disc >= 0) & (g > 1e-6), params.surge_damping * sp / g, np.inf)
                better = c < per_m
                per_m = np.where(better, c, per_m)
                level = np.where(better, k, level)
        best = per_m * self.length
        dry_edge = ~(wet[..., self.src] & wet[..., self.dst]) | ~np.isfinite(w_par)
        best = np.where(dry_edge, np.inf, best)
        return best, level, wet


def water_now(flow, x, y, t: float) -> np.ndarray:
    """True where the true flow at time ``t`` is water, or (x, y) is off the domain: the bounds are
    not a shore to keep off (leaving them ends an episode on its own)."""
    u, v = flow.velocity(x, y, np.full(np.shape(x), t))
    return (np.isfinite(u) & np.isfinite(v)) | ~inside(flow, x, y)


class Clearance:
    """The nodes a path keeps ``clearance`` m from land on: the chart once, the true flow each replan.

    The nodes with charted land (``khalasi_flow_sim.field.is_water``) within ``clearance`` of them
    are the coast's; each replan samples the true flow on the eight-point rings of those of them
    that are wet then, so a moving obstacle (the oscillating cylinder, whose whole sweep the static
    chart marks as land) keeps them out only where it is.  Ring points off the domain count as
    water (the bounds are not a shore to keep off); a flow without a chart is all water, so no
    node is left out.
    """

    def __init__(self, graph: GridGraph, flow, clearance: float):
        self.graph, self.flow, self.clearance = graph, flow, float(clearance)
        if clearance > 0:
            rx, ry = graph.ring(np.arange(graph.n_nodes), clearance)
            charted = np.all(is_water(flow, rx, ry) | ~inside(flow, rx, ry), axis=0)
            self.nodes = np.flatnonzero(~charted)
        else:
            self.nodes = np.zeros(0, dtype=np.int64)

    def usable(self, t: float, wet) -> np.ndarray:
        """(n_nodes,) bool at time ``t`` given the ``wet`` nodes: False where a ring point is dry."""
        mask = np.ones(self.graph.n_nodes, dtype=bool)
        nodes = self.nodes[np.asarray(wet)[self.nodes]]
        if len(nodes):
            rx, ry = self.graph.ring(nodes, self.clearance)
            mask[nodes] = water_now(self.flow, rx, ry, t).all(axis=0)
        return mask


def astar(graph: GridGraph, cost, start: int, goal: int):
    """A* on ``graph`` with edge ``cost`` (inf = absent) and the scaled Euclidean heuristic.

    The heuristic is ``k |n - goal|`` with ``k`` the smallest cost per metre of
    any finite edge: admissible and consistent, so the first time the goal is
    popped its cost is optimal.  Returns ``(path node list, cost)``;
    ``([], inf)`` when the goal cannot be reached.
    """
    cost = np.asarray(cost, dtype=np.float64)
    fin = np.isfinite(cost)
    if start < 0 or goal < 0 or not fin.any():
        return [], float("inf")
    k = float(np.min(cost[fin] / graph.length[fin]))
    h = (k * np.hypot(graph.node_x - graph.node_x[goal], graph.node_y - graph.node_y[goal])).tolist()
    c = cost.tolist()
    dst = graph._dst_list
    ptr = graph._indptr_list
    inf = float("inf")
    g = [inf] * graph.n_nodes
    parent = [-1] * graph.n_nodes
    closed = [False] * graph.n_nodes
    g[start] = 0.0
    heap = [(h[start], start)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        _, n = pop(heap)
        if closed[n]:
            continue
        if n == goal:
            break
        closed[n] = True
        gn = g[n]
        for e in range(ptr[n], ptr[n + 1]):
            ce = c[e]
            if ce == inf:
                continue
            m = dst[e]
            ng = gn + ce
            if ng < g[m]:
                g[m] = ng
                parent[m] = n
                push(heap, (ng + h[m], m))
    if g[goal] == inf:
        return [], inf
    path = [goal]
    while path[-1] != start:
        path.append(parent[path[-1]])
    return path[::-1], g[goal]


def shortest_path_csgraph(graph: GridGraph, cost, start: int, goal: int):
    """Same result as :func:`astar` by ``scipy.sparse.csgraph.dijkstra`` (C implementation)."""
    cost = np.asarray(cost, dtype=np.float64)
    fin = np.isfinite(cost)
    if start < 0 or goal < 0 or not fin.any():
        return [], float("inf")
    mat = csr_matrix((cost[fin], (graph.src[fin], graph.dst[fin])), shape=(graph.n_nodes, graph.n_nodes))
    dist, pred = dijkstra(mat, directed=True, indices=start, return_predecessors=True)
    if not np.isfinite(dist[goal]):
        return [], float("inf")
    path = [goal]
    while path[-1] != start:
        path.append(int(pred[path[-1]]))
    return path[::-1], float(dist[goal])


def choose_waypoint(pos, pts, lookahead: float, in_water=None, step: float = 0.5, width: float = 0.0) -> int:
    """Index into ``pts`` (the path's remaining points, the goal last) of the waypoint to steer at.

    The first point at least ``lookahead`` m from ``pos`` (the last one if none is).  With
    ``in_water`` (``(xs, ys) -> bool array``) it backs off to the nearest earlier point whose
    straight leg from ``pos`` is water at every ``step`` m, on the leg and on the two lines
    ``width`` m either side of it; the first point is the last resort (the path's next node,
    one graph edge away).
    """
    pos = np.asarray(pos, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    d = np.hypot(pts[:, 0] - pos[0], pts[:, 1] - pos[1])
    far = np.flatnonzero(d >= lookahead)
    k = int(far[0]) if len(far) else len(pts) - 1
    if in_water is None:
        return k
    sides = (0.0, -width, width) if width > 0 else (0.0,)
    while k > 0:
        a = np.linspace(0.0, 1.0, max(2, int(np.ceil(d[k] / step)) + 1))[1:]
        ex, ey = (pts[k] - pos) / max(d[k], 1e-9)
        xs = np.concatenate([pos[0] + a * d[k] * ex - w * ey for w in sides])
        ys = np.concatenate([pos[1] + a * d[k] * ey + w * ex for w in sides])
        if np.all(in_water(xs, ys)):
            break
        k -= 1
    return k


@dataclass(frozen=True)
class AStarConfig:
    """The A* baseline's parameters (see module docstring)."""

    cell: float = 5.0              # m, graph node spacing (flow grid is 1 m)
    speeds: tuple = (0.3, 0.6, 0.9, 1.2)   # m/s through-water speed levels; the cheapest per edge
    lookahead: float = 10.0        # m, waypoint distance along the path
    method: str = "astar"          # "astar" (heapq, the paper's algorithm) or "dijkstra" (csgraph)
    heading_gain: float = 1.0      # 1/s
    line_of_sight: bool = False    # back the waypoint off to one in sight over water (module docstring)
    clearance: float = 0.0         # m: nodes nearer land are unused (Clearance), legs keep it; 0 = the paper's
    los_step: float = 0.5          # m, sample spacing of that check

    def __post_init__(self):
        if self.method not in ("astar", "dijkstra"):
            raise ValueError(f"method must be 'astar' or 'dijkstra', got {self.method!r}")
        if not self.speeds or any(not (s > 0) for s in self.speeds):
            raise ValueError(f"speeds must be positive, got {self.speeds}")
        if not self.clearance >= 0:
            raise ValueError(f"clearance must be >= 0, got {self.clearance}")
        if not self.los_step > 0:
            raise ValueError(f"los_step must be > 0, got {self.los_step}")


class AStarController:
    """The paper's graph baseline: replan every step on the current flow, follow the path.

    Use through :func:`khalasi_policy.evaluation.evaluate_controller` (it calls
    ``reset(core, idx)``); ``replan_ms`` collects the measured time of each
    replan (edge weights + search) in milliseconds.
    """

    name = "astar"

    def __init__(self, config: AStarConfig = AStarConfig()):
        self.config = config
        self.core = None
        self.replan_ms: list[float] = []

    def reset(self, core, idx=None):
        self.core = core
        self.params = core.cfg.vessel
        for s in self.config.speeds:
            if s > self.params.max_speed + 1e-9:
                raise ValueError(f"A* speed level {s} m/s exceeds the vessel's max speed {self.params.max_speed:.2f}")
        self.graphs = [GridGraph(f.bounds, self.config.cell) for f in core.flows]
        self.clearances = [Clearance(g, f, self.config.clearance) for g, f in zip(self.graphs, core.flows)]
        self._done = np.zeros(core.n, dtype=bool)

    def plan(self, i: int, u, v, t: float):
        """Replan for slot i from the flow sampled on its graph at its time ``t``;
        returns (path xy, first-edge speed, cost)."""
        core, cfg = self.core, self.config
        g, cl = self.graphs[core.flow_index[i]], self.clearances[core.flow_index[i]]
        usable = None
        if len(cl.nodes):
            m = g.n_undirected
            usable = cl.usable(t, np.isfinite(u[m:]) & np.isfinite(v[m:]))
        cost, level, wet = g.edge_costs(u, v, cfg.speeds, self.params, usable)
        x, y = core.state.x[i], core.state.y[i]
        start = g.nearest_wet_node(x, y, wet)
        goal = g.nearest_wet_node(core.goal[i, 0], core.goal[i, 1], wet)
        search = astar if cfg.method == "astar" else shortest_path_csgraph
        path, total = search(g, cost, start, goal)
        speed = cfg.speeds[-1]
        if len(path) >= 2:
            e0 = int(np.flatnonzero(g.dst[g.indptr[path[0]]:g.indptr[path[0] + 1]] == path[1])[0]) + g.indptr[path[0]]
            speed = cfg.speeds[int(level[e0])]
        pts = np.stack([g.node_x[path], g.node_y[path]], -1) if path else np.zeros((0, 2))
        return pts, speed, total

    def act(self, obs, deterministic: bool = True):
        if self.core is None:
            raise RuntimeError("AStarController needs reset(core, idx) first (use it through evaluate_controller())")
        core, cfg, p = self.core, self.config, self.params
        n = core.n
        ex = np.zeros(n)
        ey = np.zeros(n)
        speed = np.zeros(n)
        active = active_slots(core, self._done)
        t_all = core.time()
        for f_i in range(len(core.flows)):
            sel = np.flatnonzero(active & (core.flow_index == f_i))
            if len(sel) == 0:
                continue
            g = self.graphs[f_i]
            t_start = time.perf_counter()
            xs = np.broadcast_to(g.sample_x, (len(sel), len(g.sample_x)))
            ys = np.broadcast_to(g.sample_y, (len(sel), len(g.sample_y)))
            u, v = core.flows[f_i].velocity(xs, ys, t_all[sel][:, None])
            t_sample = (time.perf_counter() - t_start) / len(sel)
            for j, i in enumerate(sel):
                t1 = time.perf_counter()
                pts, s, _ = self.plan(i, u[j], v[j], float(t_all[i]))
                self.replan_ms.append(1e3 * (time.perf_counter() - t1 + t_sample))
                pos = np.array([core.state.x[i], core.state.y[i]])
                target = core.goal[i]
                if len(pts) >= 2:
                    pts = np.vstack([pts[1:-1], core.goal[i][None]])
                    in_water = partial(water_now, core.flows[f_i], t=float(t_all[i])) if cfg.line_of_sight else None
                    target = pts[choose_waypoint(pos, pts, cfg.lookahead, in_water, cfg.los_step, cfg.clearance)]
                off = target - pos
                dist = max(float(np.hypot(*off)), 1e-9)
                ex[i], ey[i] = off / dist
                speed[i] = s
        w = np.nan_to_num(core.flow_true)
        ux, uy = crab_water_velocity(ex, ey, w[:, 0], w[:, 1], speed, p.max_speed)
        ux = np.where(active, ux, 0.0)
        uy = np.where(active, uy, 0.0)
        return track_water_velocity(core.state, ux, uy, p, cfg.heading_gain).astype(np.float32)
