"""Refining the oracle's grid and time step until the value converges (:func:`converge_oracle`)."""
from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from khalasi_thrusters import VesselParams

from .config import OracleConfig
from .solve import oracle_value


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
