"""Reference controllers that act on the same observation as the policy.

They read only the ``state`` vector (goal offset in the body frame), so they
run in the env, in evaluation and behind the policy node unchanged.
"""
from __future__ import annotations

import numpy as np

from .observation import nearest_dry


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
