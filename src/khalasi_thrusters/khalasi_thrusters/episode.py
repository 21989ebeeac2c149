"""How a mission step ends: the one termination rule of the env and the nodes.

After the vessel moves to its new pose p_{k+1} (step count k+1) and the flow
there is sampled, the episode status is, in this order of precedence:

* ``REACHED``     ``|p_{k+1} - goal| < goal_radius``;
* ``LEFT_DOMAIN`` ``p_{k+1}`` outside the flow's bounds (edges count as inside);
* ``COLLIDED``    the true flow at ``p_{k+1}`` is NaN: no water (land, a cylinder);
* ``TIMED_OUT``   ``k + 1 >= max_steps``;
* ``RUNNING``     otherwise.
"""
from __future__ import annotations

import numpy as np

RUNNING, REACHED, LEFT_DOMAIN, COLLIDED, TIMED_OUT = 0, 1, 2, 3, 4
STATUS_NAMES = {RUNNING: "running", REACHED: "reached", LEFT_DOMAIN: "left_domain",
                COLLIDED: "collided", TIMED_OUT: "timed_out"}
STATUS_CODES = {v: k for k, v in STATUS_NAMES.items()}


def classify(x, y, goal_x, goal_y, goal_radius: float, bounds, flow_u, flow_v, steps, max_steps: int):
    """Status codes (int array) for a batch of vessels after a step (see module doc)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    x0, x1, y0, y1 = bounds
    reached = np.hypot(x - goal_x, y - goal_y) < goal_radius
    outside = ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
    dry = ~(np.isfinite(flow_u) & np.isfinite(flow_v))
    timeout = np.asarray(steps) >= max_steps
    status = np.full(np.broadcast_shapes(x.shape, np.shape(steps)), RUNNING, dtype=np.int64)
    status = np.where(timeout, TIMED_OUT, status)
    status = np.where(dry, COLLIDED, status)
    status = np.where(outside, LEFT_DOMAIN, status)
    status = np.where(reached, REACHED, status)
    return status
