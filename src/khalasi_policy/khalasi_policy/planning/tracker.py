"""The low-level tracker both full-knowledge baselines act through: water velocity -> actions."""
from __future__ import annotations

import numpy as np

from khalasi_thrusters import VesselParams, thrust_to_duty, wrap_angle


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


def active_slots(core, done=None) -> np.ndarray:
    """Slots whose episode is still running; ``done`` (updated in place) makes 'ended' sticky.

    evaluate_controller() never resets a slot and keeps stepping ended ones with zero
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
