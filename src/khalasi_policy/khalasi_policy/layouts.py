"""Spawn layouts: where the agent starts and where its target is.

Regions are fractions of the flow's bounds, so a layout applies to any flow;
for the paper's 300 m x 100 m domain they are (metres):

``vertical`` (training, Fig. 4B)
    agent x in [10, 40], y in [10, 90]; target x in [260, 290], y in [10, 90].
``l_shaped`` (test only, Fig. 4C)
    agent in an L along the west and south edges (x in [10, 40] or y in [10, 25]),
    target in the mirrored L along the north and east edges (y in [75, 90] or
    x in [260, 290]), at least 50 m apart: many pairs need a crossing against or
    across the current.
``grid`` (Fig. 6)
    10 x 10 spawn points at the cell centres of a 10 x 10 partition of the domain
    (x = 15, 45, ..., 285; y = 5, 15, ..., 95), target fixed at (290, 50); the
    episode index picks the point (index % 100).
``upstream`` (tuning only: against the wakes' eastward inflow)
    agent x in [190, 280], target x in [40, 130], both y in [10, 90], at least
    50 m apart: a 60-240 m leg west, into the current (the shipped policy's
    benchmark time-outs were such legs; docs/generalisation.md, stage 8).
``random`` (the paper's ocean test)
    start and goal uniform in the domain less a 5 % margin, at least
    ``min_distance`` (50 m) apart.

Every layout rejects points with no water (NaN flow at t = 0) by resampling
(the grid layout reports them as ``valid=False`` instead).  ``Region`` takes
explicit boxes in metres for a user's own layout.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LAYOUT_NAMES = ("vertical", "l_shaped", "grid", "random", "upstream")


@dataclass(frozen=True)
class Box:
    """An axis-aligned box as fractions of the bounds (or metres if absolute)."""

    x0: float
    x1: float
    y0: float
    y1: float

    def to_metres(self, bounds, absolute: bool = False):
        if absolute:
            return self.x0, self.x1, self.y0, self.y1
        bx0, bx1, by0, by1 = bounds
        W, H = bx1 - bx0, by1 - by0
        return bx0 + self.x0 * W, bx0 + self.x1 * W, by0 + self.y0 * H, by0 + self.y1 * H

    def area(self):
        return (self.x1 - self.x0) * (self.y1 - self.y0)


def _sample_union(boxes, bounds, rng, absolute=False):
    areas = np.array([b.area() for b in boxes])
    b = boxes[rng.choice(len(boxes), p=areas / areas.sum())]
    x0, x1, y0, y1 = b.to_metres(bounds, absolute)
    return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])


def _wet(flow, p, t=0.0):
    u, v = flow.velocity(np.array([p[0]]), np.array([p[1]]), t)
    return bool(np.isfinite(u[0]) and np.isfinite(v[0]))


@dataclass(frozen=True)
class Region:
    """A start region and a goal region, each a union of boxes."""

    start: tuple
    goal: tuple
    min_distance: float = 0.0
    absolute: bool = False   # boxes in metres instead of fractions of the bounds

    def sample(self, flow, rng, index: int = 0, t: float = 0.0):
        for _ in range(1000):
            s = _sample_union(self.start, flow.bounds, rng, self.absolute)
            g = _sample_union(self.goal, flow.bounds, rng, self.absolute)
            if np.hypot(*(g - s)) >= self.min_distance and _wet(flow, s, t) and _wet(flow, g, t):
                return s, g, True
        raise RuntimeError(f"layout could not place a wet start/goal pair {self.min_distance} m apart in 1000 tries")


@dataclass(frozen=True)
class GridLayout:
    """n x n spawn points over the domain with one fixed target (fractions of bounds)."""

    n: int = 10
    goal: tuple = (290.0 / 300.0, 0.5)

    def points(self, bounds):
        x0, x1, y0, y1 = bounds
        fx = (np.arange(self.n) + 0.5) / self.n
        xs = x0 + fx * (x1 - x0)
        ys = y0 + fx * (y1 - y0)
        return [(x, y) for y in ys for x in xs]

    def goal_point(self, bounds):
        x0, x1, y0, y1 = bounds
        return np.array([x0 + self.goal[0] * (x1 - x0), y0 + self.goal[1] * (y1 - y0)])

    def sample(self, flow, rng, index: int = 0, t: float = 0.0):
        pts = self.points(flow.bounds)
        s = np.array(pts[index % len(pts)])
        return s, self.goal_point(flow.bounds), _wet(flow, s, t)


VERTICAL = Region(start=(Box(10 / 300, 40 / 300, 0.1, 0.9),), goal=(Box(260 / 300, 290 / 300, 0.1, 0.9),))
L_SHAPED = Region(start=(Box(10 / 300, 40 / 300, 0.1, 0.9), Box(40 / 300, 290 / 300, 0.1, 0.25)),
                  goal=(Box(10 / 300, 260 / 300, 0.75, 0.9), Box(260 / 300, 290 / 300, 0.1, 0.9)),
                  min_distance=50.0)
UPSTREAM = Region(start=(Box(190 / 300, 280 / 300, 0.1, 0.9),), goal=(Box(40 / 300, 130 / 300, 0.1, 0.9),),
                  min_distance=50.0)
RANDOM = Region(start=(Box(0.05, 0.95, 0.05, 0.95),), goal=(Box(0.05, 0.95, 0.05, 0.95),), min_distance=50.0)


def make_layout(name_or_layout):
    """A layout by name (``LAYOUT_NAMES``) or a Region/GridLayout passed through."""
    if not isinstance(name_or_layout, str):
        return name_or_layout
    layouts = {"vertical": VERTICAL, "l_shaped": L_SHAPED, "grid": GridLayout(), "random": RANDOM,
               "upstream": UPSTREAM}
    if name_or_layout not in layouts:
        raise ValueError(f"unknown layout {name_or_layout!r}; expected one of {LAYOUT_NAMES}")
    return layouts[name_or_layout]
