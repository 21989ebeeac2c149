"""Full-knowledge baselines: the paper's A* graph planner and an energy oracle.

Both plan on the *true* flow (``core.flows``), both act through the same two
thrusters, the same action map and the same energy bookkeeping as the policy
(they return actions in [-1, 1] that :class:`~khalasi_policy.env.NavigationCore`
maps to thrust), so their energies are directly comparable.

Energy of moving through water
------------------------------
At steady surge ``s`` the two thrusts sum to ``c_s s`` (``vessel.py``), so the
thrust impulse spent per second is ``c_s s`` and the vessel's velocity through
the water is ``u = s (cos yaw, sin yaw)``.  To make good a ground track along a
unit direction ``e`` in a current ``w`` at water speed ``s``, the vessel crabs:
the ground speed along ``e`` is

    g = w . e + sqrt(s^2 - |w_perp|^2),        w_perp = w - (w . e) e,

(feasible when ``|w_perp| <= s`` and ``g > 0``), and covering a length ``L``
costs the thrust impulse ``c_s s L / g`` (N s).  In still water that is
``c_s L`` whatever the speed: 16.7 N s per metre for the default vessel.

A* graph planner (the paper's "graph based" baseline)
-----------------------------------------------------
:class:`GridGraph`: an 8-connected graph of cell-centre nodes over the whole
domain (default 5 m cells: 60 x 20 nodes, 9 152 directed edges for the
300 m x 100 m cylinder channel; the flow grid is 1 m).  Each step the edge
weights are recomputed from the flow at the edge midpoints *at the current
time* (the paper: "after each step, the flow values and edge weights are
updated") as the energy above, the cheapest over the through-water speed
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
metres away (the goal itself near the end); the desired ground velocity points
at it, the desired water velocity is that minus the true flow at the vessel
(the crab solution above), and :func:`track_water_velocity` turns the vessel
to the water velocity's heading and sets the thrust sum to ``c_s s``.

Energy oracle (beyond the paper)
--------------------------------
A lower bound on the thrust impulse of *any* controller in the env, and a
feasible reference.  Relaxation (proved in :func:`solve_oracle`'s docstring):
for the real vessel started at rest, ``dt sum(|T_l| + |T_r|) >= c_s int |s| dt``
and ``|s| <= 2 T / c_s`` (1.2 m/s), so the impulse of any trajectory is at least
the cost of the kinematic problem

    minimise  c_s int |u| dt   s.t.  dp/dt = u + w(p, t),  |u| <= u_max,
              |p(t_f) - goal| < r for some t_f <= t_0 + max_steps dt,

with full knowledge of the future flow, free turning and no inertia.  Its value
function ``V(p, t)`` is computed backwards in time by semi-Lagrangian dynamic
programming on a time-expanded grid (:func:`solve_oracle`: nodes every
``cell`` metres, ``time_step`` seconds, drift plus ``headings`` x ``speeds``
water velocities; arrival points inside the goal ball cost nothing more; the
hard constraints become a stopping cost per metre still to go, which keeps the
value a lower bound and continuous).  :func:`converge_oracle` refines the cell
and then the time step until the value changes by less than 2 % and returns
the refinement table.  The bilinear interpolation's numerical diffusion makes
coarse values too *high* (the value falls as the grid is refined, and a
greedy rollout of a coarse solution can beat its own value), so only a
converged value is a lower bound; report it with its table.
:class:`OracleController` rolls the greedy policy of ``V`` out in the real env
(with inertia and turn-rate limits) through the same tracker, planning for a
deadline ``rollout_margin`` earlier than the real one: a feasible reference
whose energy is an upper bound.
"""
from __future__ import annotations

import heapq
import json
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from khalasi_flow_sim.field import velocity_on_grid
from khalasi_thrusters import VesselParams, thrust_to_duty, wrap_angle

from . import _oracle_kernels as _kernels       # imported here so its numba threading layer is set before any use



# ---- energy of a leg -----------------------------------------------------------------
def ground_speed_along(wx, wy, ex, ey, speed):
    """Ground speed along the unit direction ``(ex, ey)`` at water speed ``speed`` in current ``(wx, wy)``.

    NaN where the leg is infeasible (cross current stronger than ``speed``, or
    the resulting ground speed is not positive) or the current is NaN.
    """
    wx, wy, ex, ey, speed = (np.asarray(a, dtype=np.float64) for a in (wx, wy, ex, ey, speed))
    w_par = wx * ex + wy * ey
    w_perp2 = np.maximum(wx * wx + wy * wy - w_par * w_par, 0.0)
    disc = speed * speed - w_perp2
    with np.errstate(invalid="ignore"):
        g = w_par + np.sqrt(np.maximum(disc, 0.0))
        ok = (disc >= 0) & (g > 1e-6)
    return np.where(ok, g, np.nan)


def leg_energy(wx, wy, ex, ey, length, speed, params: VesselParams = VesselParams()):
    """Thrust impulse (N s) to cover ``length`` metres along ``e`` at water speed ``speed``; inf if infeasible."""
    g = ground_speed_along(wx, wy, ex, ey, speed)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = params.surge_damping * np.asarray(speed) * np.asarray(length) / g
    return np.where(np.isfinite(e), e, np.inf)


def crab_water_velocity(ex, ey, wx, wy, speed, max_speed):
    """Water velocity (ux, uy) that makes good direction ``e`` in current ``w`` (batched).

    Uses ``speed`` where that is feasible, else the vessel's ``max_speed``;
    where even that cannot stem the cross current, it heads into it at
    ``max_speed`` (best effort toward ``e``).
    """
    ex, ey, wx, wy = (np.asarray(a, dtype=np.float64) for a in (ex, ey, wx, wy))
    speed = np.broadcast_to(np.asarray(speed, dtype=np.float64), ex.shape)
    g = ground_speed_along(wx, wy, ex, ey, speed)
    s = np.where(np.isfinite(g), speed, max_speed)
    g = np.where(np.isfinite(g), g, ground_speed_along(wx, wy, ex, ey, max_speed))
    ux = g * ex - wx
    uy = g * ey - wy
    bad = ~np.isfinite(g)
    if bad.any():   # best effort: aim the water velocity at e*max_speed - w
        bx = ex * max_speed - wx
        by = ey * max_speed - wy
        n = np.maximum(np.hypot(bx, by), 1e-9)
        ux = np.where(bad, max_speed * bx / n, ux)
        uy = np.where(bad, max_speed * by / n, uy)
        s = np.where(bad, max_speed, s)
    return ux, uy


# ---- the low-level tracker shared by the baselines -----------------------------------------
def track_water_velocity(state, ux, uy, params: VesselParams = VesselParams(), heading_gain: float = 1.0):
    """Actions (B, 2) in [-1, 1] that steer the vessel's water velocity toward ``(ux, uy)``.

    Heading: desired yaw rate ``clip(heading_gain * e, +-turn_rate_in_place)``
    for the heading error ``e``, realised by the thrust difference
    ``T_r - T_l = c_r r / arm``; surge: thrust sum ``c_s |u| max(cos e, 0)``
    (no forward thrust while facing away).  A zero water velocity is drift (no
    thrust at all).  Thrusts are kept in [-T/2, T] giving priority to turning,
    then mapped to actions by the inverse of the duty map.
    """
    p = params
    s_des = np.hypot(ux, uy)
    psi = np.arctan2(uy, ux)
    e = wrap_angle(psi - state.yaw)
    total = p.surge_damping * s_des * np.clip(np.cos(e), 0.0, 1.0)
    r_max = p.turn_rate_in_place
    r_des = np.clip(heading_gain * e, -r_max, r_max)
    diff = p.yaw_damping * r_des / p.arm
    drift = s_des < 1e-6
    total = np.where(drift, 0.0, total)
    diff = np.where(drift, 0.0, diff)
    tl = 0.5 * (total - diff)
    tr = 0.5 * (total + diff)
    T = p.max_thrust
    over = np.maximum(np.maximum(tl, tr) - T, 0.0)   # keep the difference, lower the sum
    tl, tr = tl - over, tr - over
    tl = np.clip(tl, -0.5 * T, T)
    tr = np.clip(tr, -0.5 * T, T)
    if p.action_map == "duty":
        a = np.stack([thrust_to_duty(tl, p), thrust_to_duty(tr, p)], -1)
    else:   # paper_affine: thrust = T/4 + 3T/4 a
        a = np.stack([(tl - 0.25 * T) / (0.75 * T), (tr - 0.25 * T) / (0.75 * T)], -1)
    return np.clip(a, -1.0, 1.0)


def _active_slots(core, done=None) -> np.ndarray:
    """Slots whose episode is still running; ``done`` (updated in place) makes 'ended' sticky.

    evaluate() never resets a slot and keeps stepping ended ones with zero
    action, so a slot that reached the goal could drift out of the ball again.
    """
    x, y = core.state.x, core.state.y
    d = np.hypot(core.goal[:, 0] - x, core.goal[:, 1] - y)
    inb = np.ones(core.n, dtype=bool)
    for f_i, fl in enumerate(core.flows):
        sel = core.flow_index == f_i
        x0, x1, y0, y1 = fl.bounds
        inb[sel] = (x[sel] >= x0) & (x[sel] <= x1) & (y[sel] >= y0) & (y[sel] <= y1)
    wet = np.all(np.isfinite(core.flow_true), axis=1)
    active = (d >= core.cfg.goal_radius) & inb & wet & (core.steps < core.cfg.max_steps)
    if done is not None:
        active &= ~done
        done |= ~active
    return active


# ---- the graph ---------------------------------------------------------------------------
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

    def edge_costs(self, u, v, speeds, params: VesselParams = VesselParams()):
        """Edge energies from the flow sampled at ``sample_x, sample_y``.

        ``u, v``: (..., n_undirected + n_nodes).  Returns ``(cost, level, wet)``:
        cost (..., n_edges) in N s (inf = no edge), the index of the cheapest
        speed level per edge, and the wet-node mask (..., n_nodes).
        """
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        m = self.n_undirected
        wu, wv = u[..., :m][..., self.mid], v[..., :m][..., self.mid]
        wet = np.isfinite(u[..., m:]) & np.isfinite(v[..., m:])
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


@dataclass(frozen=True)
class AStarConfig:
    """The A* baseline's parameters (see module docstring)."""

    cell: float = 5.0              # m, graph node spacing (flow grid is 1 m)
    speeds: tuple = (0.3, 0.6, 0.9, 1.2)   # m/s through-water speed levels; the cheapest per edge
    lookahead: float = 10.0        # m, waypoint distance along the path
    method: str = "astar"          # "astar" (heapq, the paper's algorithm) or "dijkstra" (csgraph)
    heading_gain: float = 1.0      # 1/s

    def __post_init__(self):
        if self.method not in ("astar", "dijkstra"):
            raise ValueError(f"method must be 'astar' or 'dijkstra', got {self.method!r}")
        if not self.speeds or any(not (s > 0) for s in self.speeds):
            raise ValueError(f"speeds must be positive, got {self.speeds}")


class AStarController:
    """The paper's graph baseline: replan every step on the current flow, follow the path.

    Use through :func:`khalasi_policy.evaluation.evaluate` (it calls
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
        self._done = np.zeros(core.n, dtype=bool)

    def plan(self, i: int, u, v):
        """Replan for slot i from the flow sampled on its graph; returns (path xy, first-edge speed, cost)."""
        core, cfg = self.core, self.config
        g = self.graphs[core.flow_index[i]]
        cost, level, wet = g.edge_costs(u, v, cfg.speeds, self.params)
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
            raise RuntimeError("AStarController needs reset(core, idx) first (use it through evaluate())")
        core, cfg, p = self.core, self.config, self.params
        n = core.n
        ex = np.zeros(n)
        ey = np.zeros(n)
        speed = np.zeros(n)
        active = _active_slots(core, self._done)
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
                pts, s, _ = self.plan(i, u[j], v[j])
                self.replan_ms.append(1e3 * (time.perf_counter() - t1 + t_sample))
                pos = np.array([core.state.x[i], core.state.y[i]])
                target = core.goal[i]
                if len(pts) >= 2:
                    pts = np.vstack([pts[1:-1], core.goal[i][None]])
                    d = np.hypot(*(pts - pos).T)
                    far = np.flatnonzero(d >= cfg.lookahead)
                    target = pts[far[0]] if len(far) else core.goal[i]
                off = target - pos
                dist = max(float(np.hypot(*off)), 1e-9)
                ex[i], ey[i] = off / dist
                speed[i] = s
        w = np.nan_to_num(core.flow_true)
        ux, uy = crab_water_velocity(ex, ey, w[:, 0], w[:, 1], speed, p.max_speed)
        ux = np.where(active, ux, 0.0)
        uy = np.where(active, uy, 0.0)
        return track_water_velocity(core.state, ux, uy, p, cfg.heading_gain).astype(np.float32)


# ---- the energy oracle -------------------------------------------------------------------------
@dataclass(frozen=True)
class OracleConfig:
    """Discretisation of the oracle's dynamic programme (see :func:`solve_oracle`)."""

    cell: float = 2.5                    # m, value-grid spacing (single cylinder ep. 0: 251.6 N s; 0.625 m: 242.1)
    time_step: float = 0.5               # s, DP time step (a multiple of the env's dt; 0.5 s = the env's own)
    headings: int = 16                   # water-velocity directions
    speeds: tuple = (0.4, 0.8, 1.2)      # m/s water speed levels (drift, 0, is always included)
    rollout_margin: float = 0.1          # fraction of the step limit kept in reserve by the rollout policy
    rollout_headings: int = 64           # finer heading set for the rollout's greedy choice
    shortfall_penalty: float = 5.0       # stopping cost per metre short of the goal, in units of c_s
    # How V is read between nodes.  "bicubic" (Catmull-Rom) is the default: bilinear
    # interpolation overestimates a convex value and the error piles up over every DP step, so a
    # finer time step *raised* the bilinear value (1.25 m: 306 N s at 2.5 s, 366 N s at 1 s, single
    # cylinder episode 0) while the Catmull-Rom one falls, as more control freedom must (261 / 255 /
    # 253 / 250 N s at 5 / 2.5 / 1 / 0.5 s); see README "Energy oracle".
    # "monotone" is Catmull-Rom clipped to the range of the four nodes of its cell (quasi-monotone,
    # Bermejo & Staniforth 1992): no new minima for the DP's min over actions to pick.
    interpolation: str = "bicubic"       # "bicubic" | "monotone" | "bilinear"
    # "direct" interpolates V at every node's every arrival point; "split" takes the min over
    # actions on the nodes first (fixed stencils) and interpolates once per node, about an order
    # of magnitude faster, so finer cells are in reach (see _SplitSweep and README "Energy oracle").
    scheme: str = "direct"               # "direct" | "split"

    def __post_init__(self):
        if self.interpolation not in ("bicubic", "monotone", "bilinear"):
            raise ValueError("OracleConfig.interpolation must be 'bicubic', 'monotone' or 'bilinear', got "
                             f"{self.interpolation!r}")
        if self.scheme not in ("direct", "split"):
            raise ValueError(f"OracleConfig.scheme must be 'direct' or 'split', got {self.scheme!r}")
        if self.scheme == "split" and self.interpolation == "bicubic":
            # Measured: unclipped Catmull-Rom undershoots at the kinks of the min it reads, the clamp
            # at 0 keeps the undershoot, and the goal's zero spreads until V is 0 everywhere.
            raise ValueError("OracleConfig.scheme='split' needs interpolation 'monotone' or 'bilinear' (the "
                             "split scheme interpolates a min over actions, and bicubic's undershoot there grows)")


@dataclass
class OracleSolution:
    """Value function ``V[m, j, i]`` at ``t0 + m time_step`` on the node grid, and how to use it."""

    config: OracleConfig
    flow: object
    goal: np.ndarray
    goal_radius: float
    t0: float
    xs: np.ndarray
    ys: np.ndarray
    V: np.ndarray
    params: VesselParams
    penalty: float = 0.0          # N s per metre short of the goal ball (the stopping cost)
    seconds: float = 0.0
    stats: dict = field(default_factory=dict)

    def value(self, x, y, t=None) -> np.ndarray:
        """V at points (x, y) and time t (default t0), linear in time between DP levels."""
        t = self.t0 if t is None else t
        s = (float(t) - self.t0) / self.config.time_step
        m0 = int(np.clip(np.floor(s), 0, len(self.V) - 1))
        m1 = min(m0 + 1, len(self.V) - 1)
        a = float(np.clip(s - m0, 0.0, 1.0))
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        look = lambda m: _lookup(self.V[m], self.xs, self.ys, x, y, self.goal, self.goal_radius,  # noqa: E731
                                 self.penalty, self.config.interpolation)
        return (1 - a) * look(m0) + a * look(m1)

    def best_water_velocity(self, x: float, y: float, t: float, w, headings: int | None = None,
                            time_offset: float = 0.0):
        """Greedy action of V at (x, y, t): the water velocity minimising ``c_s s tau + V(next, t + tau)``.

        ``time_offset`` evaluates V that many seconds later (plan for an
        earlier deadline).  Returns ``((ux, uy), q)``.
        """
        cfg = self.config
        ux, uy = _actions(headings or cfg.rollout_headings, cfg.speeds, self.params)
        tau = cfg.time_step
        q = (self.params.surge_damping * np.hypot(ux, uy) * tau
             + self.value(x + (ux + w[0]) * tau, y + (uy + w[1]) * tau, t + time_offset + tau))
        k = int(np.argmin(q))
        return np.array([ux[k], uy[k]]), float(q[k])

    def relaxed_rollout(self, start, t=None):
        """Follow the greedy policy in the relaxed kinematics on the DP's own time grid.

        Returns a dict with ``reached``, ``cost`` (N s, c_s |u| summed) and the
        path; a check that the value is attained by a trajectory that reaches.
        """
        cfg = self.config
        t = self.t0 if t is None else t
        p = np.asarray(start, dtype=np.float64).copy()
        path = [p.copy()]
        cost = 0.0
        m_end = self.t0 + (len(self.V) - 1) * cfg.time_step
        reached = False
        while t < m_end - 1e-9:
            wu, wv = self.flow.velocity(np.array([p[0]]), np.array([p[1]]), t)
            if not (np.isfinite(wu[0]) and np.isfinite(wv[0])):
                break
            u, _ = self.best_water_velocity(p[0], p[1], t, (wu[0], wv[0]), headings=cfg.headings)
            cost += self.params.surge_damping * float(np.hypot(*u)) * cfg.time_step
            p = p + (u + np.array([wu[0], wv[0]])) * cfg.time_step
            t += cfg.time_step
            path.append(p.copy())
            if np.hypot(*(p - self.goal)) < self.goal_radius:
                reached = True
                break
        return {"reached": reached, "cost": cost, "path": np.array(path), "duration": t - self.t0}


def _bilinear(grid, xs, ys, x, y):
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


def _shortfall(x, y, goal, goal_radius, penalty):
    """The relaxation's stopping cost: ``penalty`` N s per metre still to go to the goal ball."""
    return penalty * np.maximum(np.hypot(x - goal[0], y - goal[1]) - goal_radius, 0.0)


def _catmull_rom_weights(t):
    """The four Catmull-Rom (Keys a = -1/2) weights for fractional offset t in [0, 1]."""
    t2, t3 = t * t, t * t * t
    return (0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2))


def _with_ghost_nodes(grid):
    """``grid`` (torch, 2-D) with one ghost node on every side, extrapolated linearly."""
    g = torch.cat([2 * grid[:, :1] - grid[:, 1:2], grid, 2 * grid[:, -1:] - grid[:, -2:-1]], dim=1)
    return torch.cat([2 * g[:1] - g[1:2], g, 2 * g[-1:] - g[-2:-1]], dim=0)


def _catmull_rom(grid, fi, fj, monotone: bool = False, chunk: int = 1 << 15, padded=None):
    """Catmull-Rom interpolation of ``grid[j, i]`` (torch, 2-D) at fractional node indices (fi, fj).

    Third-order accurate and exact for quadratics in the interior, unlike
    torch's bicubic ``grid_sample`` (a = -0.75, which is not even exact for a
    linear function: measured 3.342 for x at 3.3).  The taps beyond the edge
    are ghost nodes extrapolated linearly, so a linear function stays exact up
    to the border; points outside the grid are clamped onto it (the caller
    corrects them).  ``monotone`` clips the result to the range of the
    cell's four nodes.  Points go ``chunk`` at a time so the temporaries stay
    in cache (bit-identical; 2.6x faster than one whole-array pass at 1.2e7
    points, 1.1x at 3e6: ``benchmarks/oracle_kernels.py``).  ``padded`` is
    ``_with_ghost_nodes(grid)`` when the caller has it (many calls, one grid).
    """
    ny, nx = grid.shape
    flat = (_with_ghost_nodes(grid) if padded is None else padded).reshape(-1)
    stride = nx + 2
    shape = fi.shape
    fi, fj = fi.reshape(-1), fj.reshape(-1)
    out = torch.empty_like(fi)
    for s in range(0, fi.numel(), chunk):
        ci = fi[s:s + chunk].clamp(0.0, nx - 1.0)
        cj = fj[s:s + chunk].clamp(0.0, ny - 1.0)
        i0 = ci.floor().clamp(max=nx - 2)
        j0 = cj.floor().clamp(max=ny - 2)
        wx = _catmull_rom_weights(ci - i0)
        wy = _catmull_rom_weights(cj - j0)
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


def _interpolate(grid, xs, ys, x, y, mode: str = "bilinear"):
    """``grid[j, i]`` at (x, y) on the node axes, bilinear or (monotone) Catmull-Rom; NaN outside the axes."""
    if mode == "bilinear":
        return _bilinear(grid, xs, ys, x, y)
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    fi = (x - xs[0]) / (xs[1] - xs[0])
    fj = (y - ys[0]) / (ys[1] - ys[0])
    outside = (fi < -1e-9) | (fi > len(xs) - 1 + 1e-9) | (fj < -1e-9) | (fj > len(ys) - 1 + 1e-9) | ~np.isfinite(fi + fj)
    v = _catmull_rom(torch.as_tensor(np.asarray(grid), dtype=torch.float64),
                     torch.as_tensor(np.nan_to_num(fi), dtype=torch.float64),
                     torch.as_tensor(np.nan_to_num(fj), dtype=torch.float64), mode == "monotone").numpy()
    return np.where(outside, np.nan, v)


def _lookup(V, xs, ys, x, y, goal, goal_radius, penalty, mode: str = "bilinear"):
    """V at arrival points: 0 in the goal ball, the stopping cost outside the bounds, else interpolated."""
    v = _interpolate(V, xs, ys, x, y, mode)
    v = np.where(np.isnan(v), _shortfall(x, y, goal, goal_radius, penalty), v)
    return np.where(np.hypot(x - goal[0], y - goal[1]) < goal_radius, 0.0, v)


def _taps(frac: float, mode: str):
    """Tap offsets (from the floor node) and weights of the 1-D interpolation at fractional offset ``frac``."""
    if mode == "bilinear":
        return (0, 1), (1.0 - frac, frac)
    return (-1, 0, 1, 2), tuple(float(w) for w in _catmull_rom_weights(frac))


def _direct_update(V, nodes, wu, wv, tau, xs, ys, ux, uy, step_cost, goal, goal_radius, penalty, mode):
    """``min_a [c_a + V(x + (u_a + w(x)) tau)]`` at the flat ``nodes`` of the (xs, ys) grid: the DP's step.

    Every action's arrival point is read from ``V`` (2-D tensor) by ``mode``;
    one in the goal ball reads 0, one outside the bounds the stopping cost
    ``penalty`` N s per metre to the ball.  ``wu, wv``: the flow at those nodes.
    A fused numba kernel (``_oracle_kernels.direct_update``, on every core);
    returns a float32 tensor.
    """
    out = _kernels.direct_update(
        _with_ghost_nodes(V).numpy(), np.ascontiguousarray(np.asarray(nodes, dtype=np.int64)), len(ys), len(xs),
        float(xs[0]), float(ys[0]), float(xs[1] - xs[0]), float(ys[1] - ys[0]), float(xs[-1]), float(ys[-1]),
        np.asarray(ux, dtype=np.float64), np.asarray(uy, dtype=np.float64), np.asarray(step_cost, dtype=np.float64),
        np.ascontiguousarray(wu, dtype=np.float64), np.ascontiguousarray(wv, dtype=np.float64), float(tau),
        float(goal[0]), float(goal[1]), float(goal_radius), float(penalty), _kernels.MODES[mode])
    return torch.from_numpy(out)


class _SplitSweep:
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
    (:meth:`band`) take the direct update (:func:`_direct_update`) instead.  So ``G``
    is only needed where every arrival point is in the bounds, wet and on one
    side of the ball, and there it is the plain stencil: no arrival-point
    corrections.  The three parts run as fused numba kernels
    (``_oracle_kernels``; ``benchmarks/oracle_kernels.py`` times them against
    the torch passes they replaced).
    """

    tile = (128, 1024)    # G's tiles (rows, columns); 0.039 m, one thread: 2.03 s against 2.49 s in 64-row whole strips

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
            for w, (offs, ws) in ((self.wx[a], _taps(max(dx[a] - self.i0[a], 0.0), mode)),
                                  (self.wy[a], _taps(max(dy[a] - self.j0[a], 0.0), mode))):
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
            near[r0:r1, c0:c1] |= (torch.nn.functional.max_pool2d(box, 2 * B + 1, stride=1, padding=B)[0, 0] > 0).numpy()
        self._band = torch.as_tensor(np.flatnonzero(near.ravel()))
        self._band_key = key
        return self._band

    def step(self, nxt_v, wu, wv, tau):
        """``V_m`` on the nodes (flat float32 tensor) from ``V_{m+1}`` (2-D tensor) and the flow at the nodes.

        Valid away from :meth:`band`; the caller overwrites the band.
        """
        k = _kernels
        ny, nx, P = self.ny, self.nx, self.reach
        pad = torch.nn.functional.pad(_with_ghost_nodes(nxt_v), (P - 1,) * 4).numpy()   # node (j, i) at [j + P, i + P]
        f32 = np.float32                                    # V's own precision, as the torch passes had
        G = k.stencil_min(pad, P, ny, nx, self.i0, self.j0, self.wx.astype(f32), self.wy.astype(f32),
                          self.cost.astype(f32), self.order, self.mode == "monotone", *self.tile)
        # V_m(x) = G(x + w(x) tau); away from the band the read stays inside the grid
        Gp = _with_ghost_nodes(torch.from_numpy(G)).numpy()
        out = k.read_shifted(Gp, ny, nx, np.ascontiguousarray(wu * (tau / self.hx)),
                             np.ascontiguousarray(wv * (tau / self.hy)), k.MODES[self.mode])
        return torch.from_numpy(out)


def _problem_key(flow, goal, t0, horizon, cfg, params, goal_radius) -> str:
    """What a checkpoint of :func:`solve_oracle` must match: the flow, the episode and the discretisation."""
    flow_id = {"type": type(flow).__name__, "bounds": [float(b) for b in flow.bounds],
               "params": getattr(flow, "params", None), "cache": str(getattr(flow, "cache_path", ""))}
    return json.dumps({"flow": flow_id, "goal": [float(g) for g in goal], "t0": float(t0),
                       "horizon": float(horizon), "config": asdict(cfg), "params": asdict(params),
                       "goal_radius": float(goal_radius)}, sort_keys=True, default=str)


def _save_checkpoint(path: Path, state: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)                                # never a half-written checkpoint


def _load_checkpoint(path: Path, problem: str, shape) -> dict | None:
    """The saved sweep state at ``path`` if it is this problem's, else None (a foreign or broken file is ignored)."""
    if not path.exists():
        return None
    try:
        state = torch.load(path, weights_only=True)
        ok = (state["problem"] == problem and tuple(state["V"].shape) == tuple(shape)
              and 0 < int(state["m"]) and torch.isfinite(state["V"]).all())
    except Exception as e:                              # noqa: BLE001 - any unreadable file is just not resumed
        warnings.warn(f"{path}: not a readable oracle checkpoint ({e}); solving from the deadline")
        return None
    if not ok:
        warnings.warn(f"{path}: a checkpoint of another oracle problem; solving from the deadline")
        return None
    return {"m": int(state["m"]), "V": state["V"], "seconds": float(state["seconds"])}


def solve_oracle(flow, goal, t0: float, horizon: float, config: OracleConfig = OracleConfig(),
                 params: VesselParams = VesselParams(), goal_radius: float = 5.0, progress=None,
                 keep_history: bool = True, checkpoint=None,
                 checkpoint_every: float = 600.0) -> OracleSolution:
    """Minimum thrust impulse to reach ``goal`` by ``t0 + horizon`` from every grid point (relaxed problem).

    Why this is a lower bound for the env's vessel (started at rest, s(0) = 0):
    with total thrust ``F = T_l + T_r``, ``m ds/dt = F - c_s s``, so
    ``|T_l| + |T_r| >= |F| >= sign(s) F = m d|s|/dt + c_s |s|`` and integrating,
    ``int (|T_l| + |T_r|) dt >= m |s(t_f)| + c_s int |s| dt >= c_s int |s| dt``.
    The water velocity is ``s (cos yaw, sin yaw)`` with ``s`` relaxing toward
    ``F / c_s`` in ``[-T/(2 c_s), 2T/c_s]``, so ``|u| <= u_max = 2T/c_s`` and,
    dropping the turn-rate limit, any direction is allowed.  The env integrates
    the same kinematics with the flow held over each 0.5 s step.

    The hard constraints (reach the ball by the deadline, stay in the bounds
    and in water) are relaxed further into a stopping cost of
    ``shortfall_penalty`` N s per metre still to go (at the deadline, on
    leaving the bounds or entering a dry cell): every feasible trajectory pays
    no penalty, so the value stays a lower bound for any penalty, and it equals
    the constrained minimum when the penalty exceeds the marginal cost of
    reaching (default 5 c_s: stemming a 0.96 m/s current at full speed costs
    that much per metre).  Unlike an infinite "infeasible" value, the penalty
    keeps V continuous, which the interpolation needs.

    Scheme: nodes every ``cell`` metres including the bounds; backward in time
    from the stopping cost at the deadline,
    ``V_m(x) = min_a [c_s |u_a| tau + V_{m+1}(x + (u_a + w(x, t_m)) tau)]`` over
    drift and ``headings x speeds`` water velocities, ``V_{m+1}`` interpolated
    bicubic (``config.interpolation``; exactly 0 when the arrival point is in
    the goal ball); dry nodes take the stopping cost.  At ``time_step`` = the
    env's dt (0.5 s) the scheme holds the action and the flow over each step
    exactly as the env does, so only the cell is left to converge.  Cost: ``(horizon / tau) x nodes x actions`` interpolations
    (``converge_oracle`` reports measured seconds).  ``config.scheme="split"``
    computes the same step as a min over actions on the nodes followed by one
    interpolation per node (:class:`_SplitSweep`).  ``keep_history=False``
    keeps only ``V`` at t0 (all a value needs; a rollout needs every level),
    so fine cells fit in memory.

    ``checkpoint`` (a file path, with ``keep_history=False``) makes a long
    solve resumable: every ``checkpoint_every`` seconds the sweep's state
    (the step reached and ``V`` there) is saved, a later call with the same
    problem goes on from it, and the file is removed when the solve ends.  A
    file for another problem (flow, goal, times, config) is ignored and
    overwritten.  ``seconds`` then counts the earlier calls' time too.
    """
    t_start = time.perf_counter()
    cfg = config
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    nxc = max(2, int(round((x1 - x0) / cfg.cell)))
    nyc = max(2, int(round((y1 - y0) / cfg.cell)))
    xs = np.linspace(x0, x1, nxc + 1)
    ys = np.linspace(y0, y1, nyc + 1)
    X, Y = np.meshgrid(xs, ys)
    goal = np.asarray(goal, dtype=np.float64)
    tau = float(cfg.time_step)
    M = max(1, int(np.ceil(horizon / tau - 1e-9)))
    pen = cfg.shortfall_penalty * params.surge_damping
    ux, uy = _actions(cfg.headings, cfg.speeds, params)
    step_cost = params.surge_damping * np.hypot(ux, uy) * tau     # (A,)
    stop = _shortfall(X, Y, goal, goal_radius, pen)
    V = np.empty((M + 1 if keep_history else 1, nyc + 1, nxc + 1), dtype=np.float32)
    V[-1] = stop
    # The backward sweep keeps V in float32 (torch tensors); each step is the fused numba kernels of
    # _oracle_kernels: the direct update (every node, or the split scheme's band) and the split step.
    stop_t = torch.as_tensor(stop.ravel(), dtype=torch.float32)
    nxt_v = torch.as_tensor(V[-1].copy())
    split = (_SplitSweep(xs, ys, ux, uy, step_cost, tau, goal, goal_radius, cfg.interpolation)
             if cfg.scheme == "split" else None)
    every = np.arange(X.size)

    def direct(nodes, wu, wv):
        return _direct_update(nxt_v, nodes, wu[nodes], wv[nodes], tau, xs, ys, ux, uy, step_cost, goal, goal_radius,
                              pen, cfg.interpolation)

    def flow_at(m):
        wu, wv = velocity_on_grid(flow, xs, ys, t0 + m * tau)
        wu = np.asarray(wu, dtype=np.float64).ravel()
        wv = np.asarray(wv, dtype=np.float64).ravel()
        dry = ~(np.isfinite(wu) & np.isfinite(wv))
        return np.nan_to_num(wu), np.nan_to_num(wv), dry

    m_start, before = M - 1, 0.0
    if checkpoint is not None:
        if keep_history:
            raise ValueError("solve_oracle(checkpoint=...) needs keep_history=False (a checkpoint holds one level)")
        checkpoint = Path(checkpoint)
        problem = _problem_key(flow, goal, t0, horizon, cfg, params, goal_radius)
        state = _load_checkpoint(checkpoint, problem, nxt_v.shape)
        if state is not None:
            m_start, nxt_v, before = state["m"] - 1, state["V"], state["seconds"]
            if progress is not None:
                progress.update(M - 1 - m_start)              # the steps the earlier calls did
    last_save = time.perf_counter()
    dry_next = flow_at(m_start + 1)[2] if m_start + 1 < M else np.zeros(X.size, dtype=bool)
    for m in range(m_start, -1, -1):
        wu, wv, dry_np = flow_at(m)
        if split is None:
            v = direct(every, wu, wv)
        else:
            v = split.step(nxt_v, wu, wv, tau)
            band = split.band(dry_np | dry_next, wu, wv, tau).numpy()
            v[band] = direct(band, wu, wv)
        dry_next = dry_np
        nxt_v = torch.where(torch.as_tensor(dry_np), stop_t, v).reshape(X.shape)
        if keep_history or m == 0:
            V[m if keep_history else 0] = nxt_v.numpy()
        if progress is not None:
            progress.update(1)
        if checkpoint is not None and m > 0 and time.perf_counter() - last_save > checkpoint_every:
            seconds = before + time.perf_counter() - t_start
            _save_checkpoint(checkpoint, {"problem": problem, "m": m, "V": nxt_v, "seconds": seconds})
            last_save = time.perf_counter()
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
    sol = OracleSolution(cfg, flow, goal, goal_radius, float(t0), xs, ys, V, params, penalty=pen)
    sol.seconds = before + time.perf_counter() - t_start
    sol.stats = {"nodes": int(X.size), "actions": int(len(ux)), "time_steps": M,
                 "interpolations": int(X.size * len(ux) * M)}
    return sol


def _actions(headings: int, speeds, params: VesselParams):
    """Drift plus ``headings x speeds`` water velocities (ux, uy)."""
    sp = np.asarray([s for s in speeds if s > 0], dtype=np.float64)
    if np.any(sp > params.max_speed + 1e-9):
        raise ValueError(f"oracle speed levels {tuple(speeds)} exceed the vessel's max speed {params.max_speed:.2f}")
    th = 2 * np.pi * np.arange(int(headings)) / int(headings)
    ux = np.concatenate([[0.0], (sp[:, None] * np.cos(th)[None]).ravel()])
    uy = np.concatenate([[0.0], (sp[:, None] * np.sin(th)[None]).ravel()])
    return ux, uy


def oracle_value(flow, start, goal, t0: float, horizon: float, config: OracleConfig = OracleConfig(),
                 params: VesselParams = VesselParams(), goal_radius: float = 5.0, keep_history: bool = True,
                 checkpoint=None, progress=None):
    """(lower-bound value at ``start``, solution) for one episode; the value is inf if unreachable."""
    sol = solve_oracle(flow, goal, t0, horizon, config, params, goal_radius, keep_history=keep_history,
                       checkpoint=checkpoint, progress=progress)
    return float(sol.value(np.array([start[0]]), np.array([start[1]]))[0]), sol


def _coarser_steps(time_step: float, dt: float) -> float | None:
    """The next time step in the halving sequence kept a multiple of dt (5 -> 2.5 -> 1 -> 0.5 s); None at dt."""
    k = int(round(time_step / dt))
    return None if k <= 1 else (k // 2) * dt


def _next_refinement(refined: str, change: float, tol: float) -> str | None:
    """What to refine after a level that refined ``refined`` and changed the value by ``change``; None: converged."""
    if refined == "cell" and change < tol:
        return "time"
    if refined == "time" and change < tol:
        return None
    return "cell"                          # the start, or a refinement that still moved the value


def converge_oracle(flow, start, goal, t0: float, horizon: float,
                    config: OracleConfig = OracleConfig(cell=5.0, time_step=0.5), params: VesselParams = VesselParams(),
                    goal_radius: float = 5.0, tol: float = 0.02, max_levels: int = 8,
                    max_seconds: float = float("inf"), dt: float = 0.5, progress: bool = False,
                    resume: list | None = None, on_row=None, keep_history: bool = True, checkpoint=None):
    """Refine the grid and the time step until neither changes the value by ``tol`` or more.

    Schedule: halve ``cell`` until the value changes by less than ``tol``,
    then halve ``time_step`` (kept a multiple of the env's ``dt``: 5, 2.5, 1,
    0.5 s); if that changes the value by ``tol`` or more, go back to refining
    the cell at the new time step.  Converged when a cell refinement and the
    time-step refinement after it both change the value by less than ``tol``
    (or the time step is already ``dt``).  The default start is at ``dt``
    itself, where the DP holds action and flow over each step exactly as the
    env does, so only the cell is refined.  A level is skipped (and the table
    ends unconverged) when its predicted cost (4x the last solve for a cell
    refinement, 2x for a time step) exceeds ``max_seconds``, or when the table
    has ``max_levels`` rows; neither cap stops the verdict that needs no solve
    (a cell refinement under ``tol`` with the time step at ``dt``).

    Returns ``(rows, finest solution)``; each row has the discretisation, the
    value (N s), its relative change from the previous row, what was refined,
    the solve seconds and ``converged`` on the last row.  ``resume`` (the rows
    of an earlier, capped call on the same episode) goes on from its last
    level without solving the earlier ones again (the solution returned is
    then None unless a level is solved; a stricter ``tol`` than theirs can
    refine a converged table further); ``on_row(rows)`` is called after
    every level, e.g. to save them, so a long refinement can be resumed.
    ``keep_history=False`` solves keeping only V at t0 (the solution returned
    then has no rollout), so fine cells fit in memory; with it, ``checkpoint``
    (a file) makes each level's solve resumable too (see :func:`solve_oracle`).
    """
    rows = [dict(r) for r in resume] if resume else []
    cfg = config
    sol = None

    def solve_with_bar(c):
        """One level's solve, with a tqdm bar over its time steps when ``progress`` (a fine cell takes hours)."""
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=max(1, int(np.ceil(horizon / c.time_step - 1e-9))), desc=f"oracle {c.cell:g} m",
                       unit="step", mininterval=30, file=sys.stderr, leave=False)
        try:
            return oracle_value(flow, start, goal, t0, horizon, c, params, goal_radius, keep_history, checkpoint,
                                progress=bar)
        finally:
            if bar is not None:
                bar.close()

    def row(refined, change):
        rows.append({"level": len(rows), "refined": refined, "cell_m": cfg.cell, "time_step_s": cfg.time_step,
                     "headings": cfg.headings, "speeds": list(cfg.speeds), "interpolation": cfg.interpolation,
                     "scheme": cfg.scheme, "value_Ns": val, "change": change,
                     "seconds": sol.seconds, "interpolations": sol.stats["interpolations"], "converged": False})
        if progress:
            print(f"oracle level {len(rows) - 1}: cell {cfg.cell:g} m, step {cfg.time_step:g} s -> "
                  f"{val:.1f} N s (change {change:.1%}, {sol.seconds:.1f} s)", flush=True)
        if on_row is not None:
            on_row(rows)

    if rows:
        last = rows[-1]
        last["converged"] = False           # decided again below, under this call's tol
        cfg = replace(cfg, cell=float(last["cell_m"]), time_step=float(last["time_step_s"]),
                      headings=int(last["headings"]), speeds=tuple(last["speeds"]))
        val, seconds = float(last["value_Ns"]), float(last["seconds"])
        mode = _next_refinement(last["refined"], last["change"], tol)
        if mode is None:
            last["converged"] = True
            return rows, None
    else:
        val, sol = solve_with_bar(cfg)
        seconds = sol.seconds
        row("start", float("nan"))
        mode = "cell"
    while True:
        if mode == "cell":
            nxt, factor = replace(cfg, cell=cfg.cell / 2), 4.0
        else:
            ts = _coarser_steps(cfg.time_step, dt)
            if ts is None:
                rows[-1]["converged"] = True
                break
            nxt, factor = replace(cfg, time_step=ts), cfg.time_step / ts
        # The caps stop only a level that needs a solve: a cell refinement under tol at dt is converged
        # without one (the branch above), even when the table already has max_levels rows.
        if len(rows) >= max_levels or seconds * factor > max_seconds:
            break
        prev = val
        cfg = nxt
        val, sol = solve_with_bar(cfg)
        seconds = sol.seconds
        change = abs(val - prev) / max(abs(val), 1e-9)
        row(mode, change)
        mode = _next_refinement(mode, change, tol)
        if mode is None:
            rows[-1]["converged"] = True
            break
    return rows, sol


class OracleController:
    """Rolls the oracle's greedy policy out in the env (full knowledge of the future flow).

    ``reset(core, idx)`` solves one dynamic programme per episode (its seconds
    are in ``solve_seconds``, its lower-bound value in ``values``); ``act``
    picks the water velocity minimising ``c_s s tau + V(next, t + margin + tau)``
    and tracks it with :func:`track_water_velocity`.
    """

    name = "oracle"

    def __init__(self, config: OracleConfig = OracleConfig(), heading_gain: float = 1.0):
        self.config = config
        self.heading_gain = heading_gain
        self.solutions: list[OracleSolution] = []
        self.values: list[float] = []
        self.solve_seconds: list[float] = []
        self.core = None

    def reset(self, core, idx=None):
        self.core = core
        self.params = core.cfg.vessel
        horizon = core.cfg.max_steps * core.cfg.dt
        self.solutions, self.values, self.solve_seconds = [], [], []
        for i in range(core.n):
            flow = core.flows[core.flow_index[i]]
            val, sol = oracle_value(flow, core.start[i], core.goal[i], float(core.t0[i]), horizon, self.config,
                                    self.params, core.cfg.goal_radius)
            self.solutions.append(sol)
            self.values.append(val)
            self.solve_seconds.append(sol.seconds)
        self.margin = self.config.rollout_margin * horizon
        self._done = np.zeros(core.n, dtype=bool)

    def act(self, obs, deterministic: bool = True):
        if self.core is None:
            raise RuntimeError("OracleController needs reset(core, idx) first (use it through evaluate())")
        core = self.core
        ux = np.zeros(core.n)
        uy = np.zeros(core.n)
        active = _active_slots(core, self._done)
        t = core.time()
        w = np.nan_to_num(core.flow_true)
        for i in np.flatnonzero(active):
            u, _ = self.solutions[i].best_water_velocity(core.state.x[i], core.state.y[i], t[i], w[i],
                                                         time_offset=self.margin)
            ux[i], uy[i] = u
        return track_water_velocity(core.state, ux, uy, self.params, self.heading_gain).astype(np.float32)
