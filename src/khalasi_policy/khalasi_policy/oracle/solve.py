"""The oracle's backward sweep (:func:`solve_oracle`) and its solution (:class:`OracleSolution`)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from khalasi_flow_sim.field import velocity_on_grid
from khalasi_thrusters import VesselParams

from .checkpoint import load_checkpoint, problem_key, save_checkpoint
from .config import OracleConfig, actions
from .interpolation import lookup, shortfall
from .split import SplitSweep, direct_update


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
        look = lambda m: lookup(self.V[m], self.xs, self.ys, x, y, self.goal, self.goal_radius,
                                 self.penalty, self.config.interpolation)
        return (1 - a) * look(m0) + a * look(m1)

    def best_water_velocity(self, x: float, y: float, t: float, w, headings: int | None = None,
                            time_offset: float = 0.0):
        """Greedy action of V at (x, y, t): the water velocity minimising ``c_s s tau + V(next, t + tau)``.

        ``time_offset`` evaluates V that many seconds later (plan for an
        earlier deadline).  Returns ``((ux, uy), q)``.
        """
        cfg = self.config
        ux, uy = actions(headings or cfg.rollout_headings, cfg.speeds, self.params)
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
    exactly as the env does, so only the cell is left to converge.  Cost:
    ``(horizon / tau) x nodes x actions`` interpolations (``converge_oracle``
    reports measured seconds).  ``config.scheme="split"``
    computes the same step as a min over actions on the nodes followed by one
    interpolation per node (:class:`SplitSweep`).  ``keep_history=False``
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
    ux, uy = actions(cfg.headings, cfg.speeds, params)
    step_cost = params.surge_damping * np.hypot(ux, uy) * tau     # (A,)
    stop = shortfall(X, Y, goal, goal_radius, pen)
    V = np.empty((M + 1 if keep_history else 1, nyc + 1, nxc + 1), dtype=np.float32)
    V[-1] = stop
    # The backward sweep keeps V in float32 (torch tensors); each step is the fused numba kernels of
    # oracle.kernels: the direct update (every node, or the split scheme's band) and the split step.
    stop_t = torch.as_tensor(stop.ravel(), dtype=torch.float32)
    nxt_v = torch.as_tensor(V[-1].copy())
    split = (SplitSweep(xs, ys, ux, uy, step_cost, tau, goal, goal_radius, cfg.interpolation)
             if cfg.scheme == "split" else None)
    every = np.arange(X.size)

    def direct(nodes, wu, wv):
        return direct_update(nxt_v, nodes, wu[nodes], wv[nodes], tau, xs, ys, ux, uy, step_cost, goal, goal_radius,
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
        problem = problem_key(flow, goal, t0, horizon, cfg, params, goal_radius)
        state = load_checkpoint(checkpoint, problem, nxt_v.shape)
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
            save_checkpoint(checkpoint, {"problem": problem, "m": m, "V": nxt_v, "seconds": seconds})
            last_save = time.perf_counter()
    if checkpoint is not None:
        checkpoint.unlink(missing_ok=True)
    sol = OracleSolution(cfg, flow, goal, goal_radius, float(t0), xs, ys, V, params, penalty=pen)
    sol.seconds = before + time.perf_counter() - t_start
    sol.stats = {"nodes": int(X.size), "actions": int(len(ux)), "time_steps": M,
                 "interpolations": int(X.size * len(ux) * M)}
    return sol


def oracle_value(flow, start, goal, t0: float, horizon: float, config: OracleConfig = OracleConfig(),
                 params: VesselParams = VesselParams(), goal_radius: float = 5.0, keep_history: bool = True,
                 checkpoint=None, progress=None):
    """(lower-bound value at ``start``, solution) for one episode; the value is inf if unreachable."""
    sol = solve_oracle(flow, goal, t0, horizon, config, params, goal_radius, keep_history=keep_history,
                       checkpoint=checkpoint, progress=progress)
    return float(sol.value(np.array([start[0]]), np.array([start[1]]))[0]), sol
