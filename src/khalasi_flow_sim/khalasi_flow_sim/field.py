"""The one flow-field interface every part of Khalasi takes.

A flow field is any object with two members:

``bounds``
    ``(x_min, x_max, y_min, y_max)`` in metres, ENU ``map`` frame.
``velocity(x, y, t)``
    ``(u, v)`` in m/s (east, north) for numpy arrays ``x``, ``y`` of any matching
    shape and a time ``t`` in seconds (scalar or broadcastable array).  NaN where
    there is no water: land, a solid cylinder, or outside the data.

Optional members that shipped flows provide and consumers use when present:

``phase_period``
    seconds of distinct flow history; an episode starts at a seeded random time
    in ``[0, phase_period)`` (the paper's "different flow initialisations").
``peak_speed``
    the largest flow speed in m/s, used to scale thrust and normalise observations.
``params``
    a dict of the parameters that define the flow (SI units).
``velocity_on_grid(xs, ys, t)``
    ``velocity`` at the nodes of the grid with 1-D axes ``xs``, ``ys`` (shape
    (len(ys), len(xs))), faster than sampling the meshgrid point by point; the
    oracle's DP samples millions of nodes per step (see :func:`velocity_on_grid`).
``water(x, y)``
    the chart: a boolean array of the shape of ``x``, True where (x, y) is
    navigable water at every time of the record (False on land, on a fixed
    cylinder, and wherever a moving obstacle ever is).  It is static, as a
    nautical chart is; a NaN ``velocity`` inside the water is a data gap, not
    land.  A flow without it is all water (:func:`is_water`).

A user's own class with ``bounds`` and ``velocity`` works everywhere: the sim
node, the env, the baselines and the evaluation only call these.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class FlowField(Protocol):
    """Structural type of a flow field (see module docstring)."""

    @property
    def bounds(self) -> tuple[float, float, float, float]: ...

    def velocity(self, x, y, t) -> tuple[np.ndarray, np.ndarray]: ...


class FlowError(ValueError):
    """A flow could not be built or loaded; the message names the cause."""


def parse_seed(text: str, error: str) -> int:
    """The non-negative integer seed in ``text`` (a ``family:SEED`` / ``wake:SEED`` spec), else FlowError(error)."""
    try:
        seed = int(text)
    except ValueError:
        raise FlowError(error) from None
    if seed < 0:
        raise FlowError(error)
    return seed


def check_flow(flow) -> None:
    """Raise FlowError unless ``flow`` has a usable ``bounds`` and ``velocity``."""
    if not hasattr(flow, "bounds") or not callable(getattr(flow, "velocity", None)):
        raise FlowError(f"{type(flow).__name__} is not a flow field: it needs `bounds` and `velocity(x, y, t)`")
    b = tuple(float(v) for v in flow.bounds)
    if len(b) != 4 or not (b[0] < b[1] and b[2] < b[3]) or not np.all(np.isfinite(b)):
        raise FlowError(f"{type(flow).__name__}.bounds must be finite (x_min < x_max, y_min < y_max), got {b}")


def phase_period(flow) -> float:
    """Seconds of start-phase choice for ``flow`` (0 for a user flow without one)."""
    return float(getattr(flow, "phase_period", 0.0) or 0.0)


def peak_speed(flow, t: float = 0.0, n: int = 64) -> float:
    """The flow's ``peak_speed`` attribute, else a max over an n x n sample at time t."""
    p = getattr(flow, "peak_speed", None)
    if p is not None:
        return float(p)
    x0, x1, y0, y1 = flow.bounds
    xx, yy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    u, v = flow.velocity(xx, yy, t)
    return float(np.nanmax(np.hypot(u, v)))


def velocity_on_grid(flow, xs, ys, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``flow.velocity`` at the nodes of a grid: the flow's own ``velocity_on_grid`` when it has one."""
    own = getattr(flow, "velocity_on_grid", None)
    if callable(own):
        return own(xs, ys, t)
    X, Y = np.meshgrid(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64))
    u, v = flow.velocity(X, Y, t)
    return np.broadcast_to(u, X.shape), np.broadcast_to(v, X.shape)


def is_water(flow, x, y) -> np.ndarray:
    """The flow's chart at (x, y): ``flow.water`` when it has one, else True everywhere.

    Outside ``bounds`` is not water: the domain edge ends an episode like a shore.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    own = getattr(flow, "water", None)
    wet = np.ones(np.broadcast(x, y).shape, dtype=bool) if not callable(own) else np.asarray(own(x, y), dtype=bool)
    return wet & inside(flow, x, y)


def chart_raster(flow, resolution: float) -> tuple[np.ndarray, tuple[float, float]]:
    """The chart on a regular grid over ``bounds``: (water (ny, nx) bool, origin (x, y) of the lower-left corner).

    Cell centres at origin + (i + 1/2) * resolution; rows y ascending, columns x
    ascending (the OccupancyGrid convention of the ``map`` topic).
    """
    if not resolution > 0:
        raise FlowError(f"chart resolution must be > 0 m, got {resolution}")
    x0, x1, y0, y1 = (float(b) for b in flow.bounds)
    nx = max(1, int(np.ceil((x1 - x0) / resolution - 1e-9)))
    ny = max(1, int(np.ceil((y1 - y0) / resolution - 1e-9)))
    xs = x0 + (np.arange(nx) + 0.5) * resolution
    ys = y0 + (np.arange(ny) + 0.5) * resolution
    X, Y = np.meshgrid(np.minimum(xs, x1), np.minimum(ys, y1))
    return is_water(flow, X, Y), (x0, y0)


@dataclass(frozen=True)
class Chart:
    """Navigable water on a regular grid, as the ``map`` topic carries it.

    ``water`` (H, W) bool, rows y ascending, columns x ascending; ``origin`` the
    lower-left corner of cell (0, 0) in m; ``resolution`` m per cell.  The env
    and the policy node both read the chart through :meth:`water_at` of the
    same raster (:meth:`of_flow`), so they see the same shore.
    """

    water: np.ndarray
    origin: tuple
    resolution: float

    @classmethod
    def of_flow(cls, flow, resolution: float = 1.0) -> "Chart":
        water, origin = chart_raster(flow, resolution)
        return cls(water, (float(origin[0]), float(origin[1])), float(resolution))

    def cells(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row i, column j, on the grid) of the cell each (x, y) falls in, by floor."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        i = np.floor((y - self.origin[1]) / self.resolution).astype(np.int64)
        j = np.floor((x - self.origin[0]) / self.resolution).astype(np.int64)
        h, w = self.water.shape
        return i, j, (i >= 0) & (i < h) & (j >= 0) & (j < w)

    def water_at(self, x, y) -> np.ndarray:
        """True where (x, y) falls in a water cell (its cell by floor; outside the grid: False)."""
        i, j, ok = self.cells(x, y)
        out = np.zeros(i.shape, dtype=bool)
        out[ok] = self.water[i[ok], j[ok]]
        return out


def inside(flow, x, y) -> np.ndarray:
    """True where (x, y) lies inside the flow's bounds (edges included)."""
    x0, x1, y0, y1 = flow.bounds
    x = np.asarray(x)
    y = np.asarray(y)
    return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
