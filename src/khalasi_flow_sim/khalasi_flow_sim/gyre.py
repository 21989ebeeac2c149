"""The paper's analytic double and quad gyres, in metres and seconds.

Generalised gyre stream function (paper, Sec. "Double Gyre System"), in
non-dimensional coordinates ``(X, Y) = (x / L, y / L)`` and time ``tau = t / P``::

    psi = A sin(Nx pi f(X, tau)) sin(Ny pi Y)
    f   = eps sin(w tau) X^2 + (1 - 2 eps sin(w tau)) X,    w = 2 pi, eps = 0.25

Velocity ``u = -dpsi/dy``, ``v = dpsi/dx`` (divergence-free by construction).

* ``double_gyre``: Nx = 2, Ny = 1 on [0, 2] x [0, 1];
* ``quad_gyre``:   Nx = Ny = 2 on [0, 1] x [0, 1].

SI scaling (chosen to match the training cylinder wakes):

* length: ``L = length_scale`` = 150 m per unit, so the double gyre is
  300 m x 150 m (as wide as the 300 m cylinder channel) and the quad gyre
  150 m x 150 m;
* time: ``w = 2 pi`` per unit time and one unit is ``period`` = 250 s, so the
  flow repeats every 250 s = 500 control steps of 0.5 s (the oscillating
  cylinder's period); ``phase_period`` is that period;
* amplitude: ``A`` (m^2/s, the SI stream function amplitude) is chosen so the
  largest speed over space and time equals ``peak_speed`` (default 0.8 m/s;
  the cylinder wakes peak at 0.70-0.82 m/s).  For the shipped gyres the peak
  is ``(pi A / L) * Nx (1 + 2 eps)``, at the x = 0 wall when sin(w tau) = -1.

Note on the cell count: the paper writes ``Nx = 2`` on x in [0, 2], which
taken literally gives ``sin(2 pi f)`` over two units, i.e. four cells of
75 m x 150 m, the same count as its "quad" gyre.  A double gyre has two cells
(Shadden et al. 2005; the paper's Fig. 8 spawns agent and target "each in a
different gyre"), so the shipped ``double_gyre`` uses ``Nx = 1`` on [0, 2]
(two 150 m x 150 m cells); the literal reading is
``make_flow("double_gyre", nx_modes=2)``.  The quad gyre has 2 x 2 cells.

Note on the quad gyre: with the paper's ``f``, ``f(1, tau) = 1 - eps sin(w tau)``,
so the east edge x = L is not a streamline when eps != 0 and water crosses
it; that is the paper's flow as written and it is kept.

Outside the bounds the velocity is NaN (no data), per the flow interface.
"""
from __future__ import annotations

import numpy as np

from .field import FlowError

GYRES = {
    "double_gyre": {"nx_modes": 1, "ny_modes": 1, "x_extent": 2.0, "y_extent": 1.0},
    "quad_gyre": {"nx_modes": 2, "ny_modes": 2, "x_extent": 1.0, "y_extent": 1.0},
}


class GyreFlow:
    """Time-periodic generalised gyre flow (see module docstring)."""

    def __init__(self, nx_modes: int = 2, ny_modes: int = 1, x_extent: float = 2.0, y_extent: float = 1.0, *,
                 eps: float = 0.25, length_scale: float = 150.0, period: float = 250.0,
                 peak_speed: float = 0.8, name: str = "gyre"):
        for key, val in (("length_scale", length_scale), ("period", period), ("peak_speed", peak_speed),
                         ("x_extent", x_extent), ("y_extent", y_extent)):
            if not (np.isfinite(val) and val > 0):
                raise FlowError(f"{name}: {key} must be a positive finite number, got {val!r}")
        if int(nx_modes) != nx_modes or int(ny_modes) != ny_modes or nx_modes < 1 or ny_modes < 1:
            raise FlowError(f"{name}: nx_modes and ny_modes must be positive integers, got {nx_modes}, {ny_modes}")
        if not np.isfinite(eps):
            raise FlowError(f"{name}: eps must be finite, got {eps!r}")
        self.name = name
        self.nx_modes = int(nx_modes)
        self.ny_modes = int(ny_modes)
        self.x_extent = float(x_extent)
        self.y_extent = float(y_extent)
        self.eps = float(eps)
        self.omega = 2.0 * np.pi            # per non-dimensional time unit
        self.length_scale = float(length_scale)
        self.period = float(period)
        self.peak_speed = float(peak_speed)
        self.phase_period = self.period
        # speed for A = 1 m^2/s, maximised over space and time; A scales linearly
        self.amplitude = 1.0
        self.amplitude = self.peak_speed / self._max_speed_unit_amplitude()
        self._bounds = (0.0, self.x_extent * self.length_scale, 0.0, self.y_extent * self.length_scale)
        self.params = {"name": name, "nx_modes": self.nx_modes, "ny_modes": self.ny_modes,
                       "x_extent": self.x_extent, "y_extent": self.y_extent, "eps": self.eps,
                       "omega": self.omega, "length_scale": self.length_scale, "period": self.period,
                       "peak_speed": self.peak_speed, "amplitude": self.amplitude,
                       "amplitude_nondim": self.amplitude * self.period / self.length_scale ** 2}

    @classmethod
    def named(cls, name: str, **params) -> "GyreFlow":
        """``double_gyre`` or ``quad_gyre`` with any keyword of ``__init__`` overridden."""
        if name not in GYRES:
            raise FlowError(f"unknown gyre {name!r}: expected one of {tuple(GYRES)}")
        return cls(**{**GYRES[name], **params}, name=name)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return self._bounds

    # ---- non-dimensional pieces -----------------------------------------------------
    def _f(self, X, tau):
        s = np.sin(self.omega * tau)
        a = self.eps * s
        f = a * X * X + (1.0 - 2.0 * a) * X
        dfdx = 2.0 * a * X + (1.0 - 2.0 * a)
        return f, dfdx

    def _max_speed_unit_amplitude(self) -> float:
        """Peak speed (m/s) for A = 1 m^2/s over the domain and one period.

        For each (x, t) the maximum over y is analytic: |u|^2 + |v|^2 =
        c^2 (Ny^2 sin^2(a) cos^2(b) + Nx^2 f_x^2 cos^2(a) sin^2(b)) peaks at
        max(Ny |sin a|, Nx |f_x cos a|) since b = Ny pi Y spans a full
        half-wave; x and t are scanned on a fine grid that includes the walls and
        the extremes of sin(w t).
        """
        X = np.linspace(0.0, self.x_extent, 2001)[:, None]
        tau = np.concatenate([np.linspace(0.0, 1.0, 400, endpoint=False), [0.25, 0.75]])[None, :]
        f, dfdx = self._f(X, tau)
        a = self.nx_modes * np.pi * f
        m = np.maximum(self.ny_modes * np.abs(np.sin(a)), self.nx_modes * np.abs(dfdx * np.cos(a)))
        if self.y_extent * self.ny_modes < 0.5:  # y does not span a half-wave: scan it too
            Y = np.linspace(0.0, self.y_extent, 501)
            b = self.ny_modes * np.pi * Y[:, None, None]
            m = np.sqrt((self.ny_modes * np.sin(a) * np.cos(b)) ** 2
                        + (self.nx_modes * dfdx * np.cos(a) * np.sin(b)) ** 2).max(axis=0)
        return float(np.pi / self.length_scale * m.max())

    # ---- the flow interface -------------------------------------------------------
    def stream_function(self, x, y, t):
        """psi(x, y, t) in m^2/s (NaN outside the bounds)."""
        x, y, t, out = self._prepare(x, y, t)
        f, _ = self._f(x / self.length_scale, t / self.period)
        psi = self.amplitude * np.sin(self.nx_modes * np.pi * f) * np.sin(self.ny_modes * np.pi * y / self.length_scale)
        psi = np.where(out, np.nan, psi)
        return psi

    def velocity(self, x, y, t):
        """(u, v) = (-dpsi/dy, dpsi/dx) in m/s, NaN outside the bounds."""
        x, y, t, out = self._prepare(x, y, t)
        L = self.length_scale
        f, dfdx = self._f(x / L, t / self.period)
        a = self.nx_modes * np.pi * f
        b = self.ny_modes * np.pi * y / L
        c = self.amplitude * np.pi / L
        u = -c * self.ny_modes * np.sin(a) * np.cos(b)
        v = c * self.nx_modes * np.cos(a) * dfdx * np.sin(b)
        u = np.where(out, np.nan, u)
        v = np.where(out, np.nan, v)
        return u, v

    def _prepare(self, x, y, t):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        x, y, t = np.broadcast_arrays(x, y, t)
        x0, x1, y0, y1 = self._bounds
        with np.errstate(invalid="ignore"):
            out = ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)) | ~np.isfinite(t)
        return x, y, t, out

    def __repr__(self) -> str:
        return (f"GyreFlow({self.name}: {self._bounds[1]:.0f} m x {self._bounds[3]:.0f} m, "
                f"peak {self.peak_speed} m/s, period {self.period} s)")
