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

A user's own class with ``bounds`` and ``velocity`` works everywhere: the sim
node, the env, the baselines and the evaluation only call these.
"""
from __future__ import annotations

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


def inside(flow, x, y) -> np.ndarray:
    """True where (x, y) lies inside the flow's bounds (edges included)."""
    x0, x1, y0, y1 = flow.bounds
    x = np.asarray(x)
    y = np.asarray(y)
    return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
