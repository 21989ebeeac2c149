"""Energy of a straight leg through a current, and the water velocity that makes it good (crabbing).

See :mod:`khalasi_policy.planning` for the formulas.
"""
from __future__ import annotations

import numpy as np

from khalasi_thrusters import VesselParams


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
