"""Reference controllers that act on the same observation as the policy.

They read only the ``state`` vector (goal offset in the body frame), so they
run in the env, in evaluation and behind the policy node unchanged.
"""
from __future__ import annotations

import numpy as np

from .observation import nearest_dry
from .planning.legs import crab_water_velocity


def deadline_kwargs(controller, deadline_s: float) -> dict:
    """The keyword that hands ``controller.act`` the deadline (s) the state's time left is a fraction of:
    ``{"deadline_s": ...}`` for a controller that flies to one (a ``Policy``: it has a default
    ``deadline_s``), nothing for the baselines, whose ``act`` takes none.  Passed per call, never written
    into the controller, so one policy shared by several pilots serves each its own deadline."""
    return {"deadline_s": float(deadline_s)} if hasattr(controller, "deadline_s") else {}


class DriftController:
    """Zero thrust: the vessel drifts with the current."""

    name = "drift"

    def act(self, obs, deterministic: bool = True):
        return np.zeros((len(obs["state"]), 2), dtype=np.float32)


class GoToGoalController:
    """Flow-unaware: steer the heading at the goal, cruise at a fixed duty.

    Heading error e = atan2(goal_y_body, goal_x_body); actions
    ``(cruise - gain e, cruise + gain e)`` clipped to [-1, 1] (more right thrust
    turns left, CCW).
    """

    name = "go_to_goal"

    def __init__(self, cruise: float = 0.25, gain: float = 1.0):
        self.cruise = float(cruise)
        self.gain = float(gain)

    def act(self, obs, deterministic: bool = True):
        s = np.asarray(obs["state"])
        e = np.arctan2(s[:, 1], s[:, 0])
        a = np.stack([self.cruise - self.gain * e, self.cruise + self.gain * e], -1)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def steer_around_land(state, chart, cell_size: float, radius: float, distance_scale: float) -> np.ndarray:
    """The state with its goal offset turned to skirt charted land ((B, D) copy, float32).

    Where the nearest dry cell of ``chart`` ((B, N, N), world-aligned, cells of
    ``cell_size`` m, :func:`observation.nearest_dry`) lies within ``radius`` m,
    the goal lies beyond it (its distance, state 0-1 times ``distance_scale``,
    exceeds the cell's) and the goal's bearing points toward it, the bearing is
    blended with the land's tangent on the goal's side and, closer in, turned
    away: h = (1 - w) g + w t - w^2 n with w = 1 - d / radius (n: unit vector to
    the cell; t: n turned 90 degrees, on the side of g, of the heading where g
    points straight at the land).  Only the direction of the goal offset
    changes, so a controller that steers at the goal (:class:`GoToGoalController`)
    steers around the land instead, and elsewhere acts as before.  State entries
    8-9 are cos / sin of the yaw (observation.build_observation).
    """
    s = np.array(state, dtype=np.float64)
    dist, nx, ny = nearest_dry(chart, cell_size)
    c, sn = s[:, 8], s[:, 9]
    gbx, gby = s[:, 0], s[:, 1]
    gnorm = np.hypot(gbx, gby)
    safe = np.where(gnorm > 0, gnorm, 1.0)
    gx, gy = (c * gbx - sn * gby) / safe, (sn * gbx + c * gby) / safe     # goal bearing, world frame
    toward = gx * nx + gy * ny
    w = np.clip(1.0 - dist / radius, 0.0, 1.0)
    steer = (w > 0) & (toward > 0) & (gnorm * distance_scale > dist)
    if not steer.any():
        return s.astype(np.float32)
    tx, ty = -ny, nx
    side = np.sign(gx * tx + gy * ty)
    side = np.where(side == 0, np.sign(c * tx + sn * ty), side)
    side = np.where(side == 0, 1.0, side)
    tx, ty = side * tx, side * ty
    hx = (1 - w) * gx + w * tx - w * w * nx
    hy = (1 - w) * gy + w * ty - w * w * ny
    hn = np.hypot(hx, hy)
    hn = np.where(hn > 0, hn, 1.0)
    hx, hy = hx / hn * gnorm, hy / hn * gnorm                                 # keep the offset's length
    bx, by = c * hx + sn * hy, -sn * hx + c * hy                              # back to the body frame
    s[:, 0] = np.where(steer, bx, gbx)
    s[:, 1] = np.where(steer, by, gby)
    return s.astype(np.float32)


def crab_toward_goal(state, speed: float, flow_scale: float, max_speed: float) -> np.ndarray:
    """The state with its goal offset turned to the water heading that holds the goal bearing over ground
    ((B, D) copy, float32).

    The vessel has no sway, so over ground it moves at its surge along the heading plus the current; a
    controller that points the bow at the goal (:class:`GoToGoalController`) is set off the line by any
    cross-current and closes on the goal along a curve, paying the damping over the longer path through
    the water.  Here the goal offset (state 0-1, body frame) is turned to the water velocity that makes
    good the goal's bearing in the measured current (state 4-5 times ``flow_scale``, m/s, body frame) at
    water speed max(surge (state 2 times ``flow_scale``), ``speed``) (``planning.legs.crab_water_velocity``,
    A*'s own path follower: where that speed cannot stem the cross-current it assumes ``max_speed``, and
    where even that cannot it heads into the current).  Only the offset's direction changes.
    """
    s = np.array(state, dtype=np.float64)
    gx, gy = s[:, 0], s[:, 1]
    gnorm = np.hypot(gx, gy)
    safe = np.where(gnorm > 0, gnorm, 1.0)
    water = np.maximum(flow_scale * s[:, 2], float(speed))
    ux, uy = crab_water_velocity(gx / safe, gy / safe, flow_scale * s[:, 4], flow_scale * s[:, 5], water,
                                 float(max_speed))
    un = np.hypot(ux, uy)
    turn = (gnorm > 0) & (un > 1e-9)
    un = np.where(turn, un, 1.0)
    s[:, 0] = np.where(turn, ux / un * gnorm, gx)
    s[:, 1] = np.where(turn, uy / un * gnorm, gy)
    return s.astype(np.float32)
