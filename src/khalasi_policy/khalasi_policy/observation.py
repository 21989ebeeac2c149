"""The policy's observation, built the same way by the env and the policy node.

``grid`` (4, N, N) float32: the GPR reconstruction as published on
``flow/reconstruction`` (rows = y ascending, columns = x ascending, world
frame), normalised: mean vx, vy divided by ``flow_scale`` (m/s); std vx, vy
divided by the GP's prior std per component, so they lie in [0, 1] (0 at a
sample, 1 far from all samples).  Raw std values are 0.005-0.05 m/s and a
network would ignore them.

``state`` (10,) float32: the paper's state vector, with vectors expressed in
the body frame (x forward, y left) so that the same manoeuvre looks the same
at any heading, and the heading as (cos, sin) so it does not jump at +-pi:

    0-1  goal offset (body frame) / distance_scale, clipped to [-3, 3]
    2    surge speed / flow_scale          (the propulsion velocity u is surge along the heading)
    3    yaw rate / yaw_rate_scale
    4-5  measured flow at the vessel (body frame) / flow_scale
    6    vorticity  dv/dx - du/dy at the vessel * gradient_scale / flow_scale
    7    divergence du/dx + dv/dy at the vessel * gradient_scale / flow_scale
    8-9  cos(yaw), sin(yaw)

Optional extensions (off in the shipped policies; chart and time left on in the generalist):

* ``chart=True`` appends grid channel 4, the chart: 1 where the cell centre is
  navigable water (``khalasi_flow_sim.is_water``: the flow's static land mask and
  the domain, i.e. the ``map`` topic), 0 elsewhere.  A boat knows its shore
  from a chart; without a map, all is water.
* ``route_clearance`` > 0 (m) replaces the goal of the goal offset (state 0-1)
  by the waypoint of a route around charted land that keeps that clearance
  (:mod:`khalasi_policy.planning.chart_route`; the goal itself wherever the
  straight line to it is clear), so prior, shield and residual all steer at it.
  It reads the chart (the ``map`` topic) whether or not the grid has the chart
  channel: a policy trained without a chart can be routed too.
* ``route_remaining=True`` (needs ``route_clearance``) adds the key
  ``"route_remaining"`` (B,), the chart route's remaining length to the goal
  (m; the straight distance where the goal is in sight).  It feeds no
  network: a pace (``SACConfig.shield_pace_route``) measures the water still
  to cross with it, where the goal offset says only how far the next waypoint
  is (at most ``route_lookahead`` m).
* ``time_left=True`` appends state entry 10, the fraction of the mission's step
  budget still left (1 at the start, 0 at the deadline).  With a hard step
  limit, an observation without it is not Markov: the same pose is worth less
  near the deadline, and a time-out can then be a terminal failure instead of
  a bootstrapped truncation.

The paper lists "two local flow-gradient terms"; we take vorticity and
divergence of the reconstructed mean (the GP mean is not divergence-free, and
real surface currents are not either), by central differences of the mean
grid's four centre cells (:func:`grid_gradients`), so the policy node computes
them from the published grid alone.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

STATE_DIM = 10          # the base state; time_left adds one entry (state_dim)
GRID_CHANNELS = 4       # the base grid; chart adds one channel (grid_channels)


@dataclass(frozen=True)
class ObservationConfig:
    flow_scale: float = 0.8          # m/s, the design peak current
    distance_scale: float = 100.0    # m
    yaw_rate_scale: float = 0.5      # rad/s
    gradient_scale: float = 10.0     # m (a cylinder diameter)
    chart: bool = False              # grid channel 4: navigable water
    time_left: bool = False          # state entry 10: fraction of the step budget left
    route_clearance: float = 0.0     # m; > 0: the goal offset is the chart route's waypoint
    route_lookahead: float = 30.0    # m, how far along the route the waypoint may lie
    route_cell: float = 2.0          # m, the route planner's grid
    route_remaining: bool = False    # key "route_remaining": the route's length to the goal (m)

    def __post_init__(self):
        if self.route_clearance < 0 or not self.route_lookahead > 0 or not self.route_cell > 0:
            raise ValueError(f"observation route: clearance must be >= 0, lookahead and cell > 0, got "
                             f"{self.route_clearance}, {self.route_lookahead}, {self.route_cell}")
        if self.route_remaining and not self.route_clearance > 0:
            raise ValueError("observation route_remaining needs a route (route_clearance > 0)")

    def as_dict(self):
        return asdict(self)

    @property
    def grid_channels(self) -> int:
        return GRID_CHANNELS + int(self.chart)

    @property
    def state_dim(self) -> int:
        return STATE_DIM + int(self.time_left)


def grid_gradients(mean, resolution: float):
    """Velocity gradients at the grid centre from the 2 x 2 centre cells (N even).

    ``mean`` (B, 2, N, N), rows y, columns x; returns (B, 2, 2) with
    ``g[:, c, 0] = d v_c / dx`` and ``g[:, c, 1] = d v_c / dy``.
    """
    m = np.asarray(mean)
    n = m.shape[-1] // 2
    blk = m[..., n - 1:n + 1, n - 1:n + 1]
    ddx = (blk[..., :, 1] - blk[..., :, 0]).mean(-1) / resolution
    ddy = (blk[..., 1, :] - blk[..., 0, :]).mean(-1) / resolution
    return np.stack([ddx, ddy], axis=-1)


def centre_flow(mean):
    """The reconstruction at the vessel: the mean of the 2 x 2 centre cells (N even), (B, 2) m/s.

    ``mean`` (B, 2, N, N).  What the observation's measured flow is when the
    sensor has no sample for a stamp (a dropout), in the env and the node alike.
    """
    m = np.asarray(mean, dtype=np.float64)
    n = m.shape[-1] // 2
    return m[..., n - 1:n + 1, n - 1:n + 1].mean(axis=(-2, -1))


def build_observation(cfg: ObservationConfig, *, mean, std, prior_std, gradients, x, y, yaw, surge, yaw_rate,
                      goal_x, goal_y, flow_u, flow_v, water=None, time_left=None, route_remaining=None):
    """Batched observation dict: grid (B, C, N, N), state (B, D), float32 (C, D: the config's), and with
    ``cfg.route_remaining`` route_remaining (B,) float32 m (``route_remaining`` (B,) needed then).

    ``mean``, ``std`` (B, 2, N, N) in m/s; ``prior_std`` (2,); ``gradients``
    (B, 2, 2) with ``g[:, c, axis] = d v_c / d axis``; ``water`` (B, N, N) bool
    on the grid's cells (needed with ``cfg.chart``; None = all water);
    ``time_left`` (B,) in [0, 1] (needed with ``cfg.time_left``); the rest (B,) arrays.
    """
    mean = np.asarray(mean)
    std = np.asarray(std)
    B = mean.shape[0]
    grid = np.empty((B, cfg.grid_channels) + mean.shape[2:], dtype=np.float32)
    grid[:, 0:2] = mean / cfg.flow_scale
    grid[:, 2:4] = std / np.asarray(prior_std, dtype=np.float64)[None, :, None, None]
    if cfg.chart:
        grid[:, 4] = 1.0 if water is None else np.asarray(water, dtype=np.float32)
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = np.asarray(goal_x) - x, np.asarray(goal_y) - y
    g = np.asarray(gradients)
    state = np.stack([
        np.clip((c * dx + s * dy) / cfg.distance_scale, -3, 3),
        np.clip((-s * dx + c * dy) / cfg.distance_scale, -3, 3),
        np.asarray(surge) / cfg.flow_scale,
        np.asarray(yaw_rate) / cfg.yaw_rate_scale,
        (c * flow_u + s * flow_v) / cfg.flow_scale,
        (-s * flow_u + c * flow_v) / cfg.flow_scale,
        (g[:, 1, 0] - g[:, 0, 1]) * cfg.gradient_scale / cfg.flow_scale,
        (g[:, 0, 0] + g[:, 1, 1]) * cfg.gradient_scale / cfg.flow_scale,
        c, s,
    ] + ([np.clip(np.broadcast_to(np.asarray(1.0 if time_left is None else time_left, dtype=np.float64), (B,)), 0, 1)]
         if cfg.time_left else []), axis=-1).astype(np.float32)
    obs = {"grid": grid, "state": np.nan_to_num(state, nan=0.0, posinf=3.0, neginf=-3.0)}
    if cfg.route_remaining:
        if route_remaining is None:
            raise ValueError("observation route_remaining needs the route's remaining lengths")
        obs["route_remaining"] = np.broadcast_to(np.asarray(route_remaining, dtype=np.float32), (B,)).copy()
    return obs


def made_good(state, flow_scale: float) -> np.ndarray:
    """Velocity made good toward the goal (m/s, (B,)) from the observation's state alone.

    Over ground the boat moves at surge along its heading plus the current
    (the vessel has no sway), so in the body frame v = (surge + flow_x, flow_y);
    its component along the goal offset (state 0-1) is what brings the goal
    closer.  State entries 2, 4, 5 are scaled by ``flow_scale``.
    """
    s = np.asarray(state, dtype=np.float64)
    gx, gy = s[:, 0], s[:, 1]
    norm = np.hypot(gx, gy)
    norm = np.where(norm > 0, norm, 1.0)
    return flow_scale * ((s[:, 2] + s[:, 4]) * gx + s[:, 5] * gy) / norm


def _cell_offsets(n: int, cell_size: float):
    """Each chart cell's centre from the boat (m), (N, N) each: cx[i, j] (x, columns), cy[i, j] (y, rows), and
    their distance d (cell (i, j) at ((j + 0.5) * cell_size - N * cell_size / 2, (i + 0.5) * ... ))."""
    c = (np.arange(n) + 0.5) * cell_size - 0.5 * n * cell_size
    cx, cy = np.meshgrid(c, c)
    return cx, cy, np.hypot(cx, cy)


def nearest_dry(chart, cell_size: float):
    """The nearest dry cell of the chart channel: its distance (m) and unit direction (world frame) from the boat.

    ``chart`` (B, N, N) is grid channel 4 (1 = navigable water); the grid is
    agent-centred and world-aligned, so cell (i, j) has its centre
    ((j + 0.5) * cell_size - N * cell_size / 2, (i + 0.5) * cell_size - N * cell_size / 2)
    from the boat, in metres.  Returns (distance, nx, ny), each (B,); a row with
    no dry cell has distance inf and direction (0, 0).
    """
    chart = np.asarray(chart)
    b = chart.shape[0]
    cx, cy, d = _cell_offsets(chart.shape[-1], cell_size)
    d = d.ravel()
    dd = np.where(chart.reshape(b, -1) < 0.5, d[None], np.inf)
    k = dd.argmin(axis=1)
    dist = dd[np.arange(b), k]
    dry = np.isfinite(dist)
    nx = np.where(dry, cx.ravel()[k] / d[k], 0.0)
    ny = np.where(dry, cy.ravel()[k] / d[k], 0.0)
    return dist, nx, ny


def shore_within(chart, cell_size: float, radius: float) -> np.ndarray:
    """Whether any dry cell of the chart channel lies within ``radius`` m of the boat ((B,) bool), by
    :func:`nearest_dry`'s distance."""
    return nearest_dry(chart, cell_size)[0] <= radius


def onshore_speed(state, chart, cell_size: float, radius: float, flow_scale: float) -> np.ndarray:
    """How fast the boat is being set onto land (m/s, (B,)): the velocity over ground's component along the
    mean bearing of every dry cell of the chart channel within ``radius`` m; 0 where no dry cell lies that near.

    The velocity over ground is :func:`made_good`'s (body frame (surge + flow_x, flow_y), state entries 2,
    4, 5 scaled by ``flow_scale``), turned to the world frame by the yaw (state 8-9).  The mean bearing, not
    the nearest cell's: a straight shore or the domain edge seen through 4 m cells has its nearest cells at a
    diagonal, so the nearest one alone would call a boat sliding along the edge onshore or offshore by the
    tie-break.  Negative: moving away from that land.
    """
    s = np.asarray(state, dtype=np.float64)
    chart = np.asarray(chart)
    cx, cy, d = _cell_offsets(chart.shape[-1], cell_size)
    near = (chart < 0.5) & (d[None] <= radius)                          # (B, N, N)
    safe = np.where(d > 0, d, 1.0)                                      # an odd grid has a cell at the boat
    mx = (near * (cx / safe)[None]).sum(axis=(1, 2))
    my = (near * (cy / safe)[None]).sum(axis=(1, 2))
    norm = np.hypot(mx, my)
    vbx, vby = flow_scale * (s[:, 2] + s[:, 4]), flow_scale * s[:, 5]
    cos, sin = s[:, 8], s[:, 9]
    vx, vy = cos * vbx - sin * vby, sin * vbx + cos * vby
    # dry cells all round (norm 0 with land near) have no bearing: no set onto it is measured
    return np.where(norm > 0, (vx * mx + vy * my) / np.where(norm > 0, norm, 1.0), 0.0)


def set_onshore(state, chart, cell_size: float, radius: float, flow_scale: float) -> np.ndarray:
    """Whether the boat is being set onto land ((B,) bool): a dry cell of the chart channel lies within
    ``radius`` m and the velocity over ground points toward the dry cells there (:func:`onshore_speed` > 0)."""
    return onshore_speed(state, chart, cell_size, radius, flow_scale) > 0


def chart_channel(grid):
    """The chart channel (B, N, N) of an observation grid, or None where the grid has none."""
    grid = np.asarray(grid)
    return grid[:, GRID_CHANNELS] if grid.shape[1] > GRID_CHANNELS else None
