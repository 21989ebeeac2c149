"""A seeded procedural family of training worlds: ``make_flow("family:SEED")``.

Each seed draws one world, built from analytic parts so a world costs nothing to
make and any number of them can be sampled during training:

* a domain of W x H metres (W in [150, 350], H in [100, 250]);
* a **mean current** of random direction and strength (zero included), whose
  strength breathes slowly in time;
* **advected shielded vortices** (0-12, either sign, core radius 5-25 m): a
  Gaussian streamfunction each, so a vortex has no net circulation and no 1/r
  tail (a Lamb-Oseen tail would reach across the domain and jump where the
  periodic images wrap), carried by the mean current and wrapped around the
  domain so they re-enter;
* **travelling Fourier modes** of a streamfunction (0-5, wavelengths 40-300 m),
  divergence-free meanders and eddies of other scales;
* **land**: random elliptic islands (0-4) and, in some worlds, a wavy coastline
  along one edge; the flow is NaN there and tapers to zero within ``taper`` m
  of the shore (so a current does not run straight into a coast).

The sum is rescaled so its peak speed is a drawn ``peak`` in [0.05, 0.95] m/s
(the peak of a 48 x 48 sample at six times: a finer sample finds up to ~10 %
more where a vortex core meets the mean current):
from still water to most of the vessel's 1.2 m/s, so a policy cannot count on a
helpful current.  The chart (``water``) is exactly the land mask.

``family:SEED:calm`` is the same world (domain, land, the shape of its flow) at
a **calm** peak instead: exactly still water in 30 % of seeds, otherwise a peak
in [0.02, 0.3] m/s (drawn from the seed too).  A world's peak is drawn
uniformly, so weak water is rare in the plain family; calm worlds let training
see enough of it that a policy cannot learn a current it expects everywhere.

``family:SEED:cells`` is the seed's domain and land with its flow replaced by a
**cellular lattice**: psi = A sin(pi (x' - b sin(w t + phi)) / Lx) sin(pi y' / Ly)
in a frame rotated by a drawn angle and offset, cells Lx, Ly of 40-130 m, a
lateral oscillation b of up to 0.3 Lx with a period of 150-800 s, over the
seed's mean current at 0-0.3 of the lattice's speed, rescaled to a peak of
0.3-0.9 m/s (all drawn from the seed's own cells stream).  These are the
circulations a boat can ride (closed cells that turn and return), which the
plain worlds' advected vortices and travelling modes rarely hold still long
enough to ride.  The evaluation gyres use another modulation (the double gyre's
x^2 term), are axis-aligned and have no mean current, so no cells world is one
of them.

The family shares no instance with any evaluation flow (the gyres, the ocean
samples, the cylinder wakes): it has no cylinder wakes, and its worlds are drawn
from seeds.  Seeds below :data:`VALIDATION_SEED0` are training worlds, seeds from
it on are held out for choosing a snapshot.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

#: Family seeds from here on are never used for training (snapshot selection only).
VALIDATION_SEED0 = 1_000_000

#: Calm worlds (``family:SEED:calm``): the fraction that is exactly still, and the peak range of the rest (m/s).
CALM_STILL_FRACTION = 0.3
CALM_PEAK = (0.02, 0.3)
CALM_STREAM = 1           # the calm peak's own random stream, so the world's geometry stays the seed's
CELLS_STREAM = 2          # the cells lattice's own random stream (the geometry stays the seed's)
#: Cells worlds (``family:SEED:cells``): cell sides (m), lattice peak range after rescaling (m/s).
CELLS_SIZE = (40.0, 130.0)
CELLS_PEAK = (0.3, 0.9)

# (seed, cells) -> peak speed of the unscaled flow (a 48 x 48 sample at six times), shared by a seed's plain and
# calm world (the same unscaled flow); a cells world has its own.
_RAW_PEAKS: dict[tuple[int, bool], float] = {}

# Shielded vortex: psi = A exp(-r^2 / rc^2) has |v| = 2 A r / rc^2 exp(-r^2 / rc^2), whose
# peak at r = rc / sqrt(2) is A sqrt(2) / rc exp(-1/2).
_PEAK_PER_AMP = np.sqrt(2.0) * np.exp(-0.5)


@dataclass(frozen=True)
class FamilyParams:
    """One world's parameters (SI), all drawn from the seed by :func:`draw_params`."""

    seed: int
    width: float
    height: float
    peak: float                   # m/s, target peak speed after rescaling
    mean_speed: float             # m/s before rescaling
    mean_dir: float               # rad, ENU
    mean_breath: float            # relative amplitude of the mean current's oscillation
    mean_period: float            # s
    mean_phase: float
    vortices: tuple               # (x0, y0, core radius m, streamfunction amplitude m^2/s) per vortex
    modes: tuple                  # (kx, ky, amplitude m^2/s, omega rad/s, phase) per mode
    islands: tuple                # (cx, cy, a, b, angle) per ellipse
    coast: tuple                  # () or (edge 0..3, depth m, ((amp, k, phase), ...))
    taper: float = 8.0            # m


@dataclass(frozen=True)
class CellsParams:
    """A cells world's lattice (SI), drawn from the seed's cells stream by :func:`draw_cells`."""

    lx: float                     # m, cell side along the lattice's x'
    ly: float                     # m, along y'
    angle: float                  # rad, the lattice's x' from east
    ox: float                     # m, the lattice's origin
    oy: float
    wobble: float                 # m, lateral oscillation amplitude b
    period: float                 # s, of the oscillation
    phase: float
    mean_fraction: float          # the seed's mean current, relative to the lattice's unscaled peak (1)
    peak: float                   # m/s after rescaling


def draw_cells(seed: int) -> CellsParams:
    rng = np.random.default_rng([int(seed), CELLS_STREAM])
    lx, ly = (float(rng.uniform(*CELLS_SIZE)) for _ in range(2))
    return CellsParams(lx=lx, ly=ly, angle=float(rng.uniform(0.0, np.pi)), ox=float(rng.uniform(0.0, 2 * lx)),
                       oy=float(rng.uniform(0.0, 2 * ly)), wobble=float(rng.uniform(0.0, 0.3) * lx),
                       period=float(rng.uniform(150.0, 800.0)), phase=float(rng.uniform(0.0, 2 * np.pi)),
                       mean_fraction=float(rng.uniform(0.0, 0.3)), peak=float(rng.uniform(*CELLS_PEAK)))


def draw_params(seed: int) -> FamilyParams:
    rng = np.random.default_rng([0x6B68616C, int(seed)])
    W = float(rng.uniform(150.0, 350.0))
    H = float(rng.uniform(100.0, 250.0))
    mean_speed = float(rng.choice([0.0, rng.uniform(0.0, 0.8)], p=[0.15, 0.85]))
    vort = []
    for _ in range(int(rng.integers(0, 13))):
        rc = rng.uniform(5.0, 25.0)
        vmax = rng.uniform(0.1, 0.6)
        amp = rng.choice([-1.0, 1.0]) * vmax * rc / _PEAK_PER_AMP
        vort.append((float(rng.uniform(0, W)), float(rng.uniform(0, H)), float(rc), float(amp)))
    modes = []
    for _ in range(int(rng.integers(0, 6))):
        lam = rng.uniform(40.0, 300.0)
        th = rng.uniform(0, 2 * np.pi)
        k = 2 * np.pi / lam
        speed = rng.uniform(0.05, 0.3)
        period = rng.uniform(100.0, 1000.0)
        modes.append((float(k * np.cos(th)), float(k * np.sin(th)), float(speed / k),
                      float(rng.choice([-1, 1]) * 2 * np.pi / period), float(rng.uniform(0, 2 * np.pi))))
    if not vort and not modes and mean_speed == 0.0:
        mean_speed = float(rng.uniform(0.1, 0.5))
    islands = []
    for _ in range(int(rng.choice(5, p=[0.4, 0.25, 0.15, 0.1, 0.1]))):
        a = rng.uniform(5.0, 30.0)
        islands.append((float(rng.uniform(0.15, 0.85) * W), float(rng.uniform(0.15, 0.85) * H), float(a),
                        float(a * rng.uniform(0.4, 1.0)), float(rng.uniform(0, np.pi))))
    coast = ()
    if rng.uniform() < 0.35:
        waves = tuple((float(rng.uniform(2.0, 12.0)), float(2 * np.pi / rng.uniform(40.0, 200.0)),
                       float(rng.uniform(0, 2 * np.pi))) for _ in range(2))
        coast = (int(rng.integers(0, 4)), float(rng.uniform(8.0, 30.0)), waves)
    return FamilyParams(seed=int(seed), width=W, height=H, peak=float(rng.uniform(0.05, 0.95)),
                        mean_speed=mean_speed, mean_dir=float(rng.uniform(-np.pi, np.pi)),
                        mean_breath=float(rng.uniform(0.0, 0.3)), mean_period=float(rng.uniform(200.0, 1000.0)),
                        mean_phase=float(rng.uniform(0, 2 * np.pi)), vortices=tuple(vort), modes=tuple(modes),
                        islands=tuple(islands), coast=coast)


class FamilyFlow:
    """One world of the family (see module docstring); the flow interface plus ``water``."""

    phase_period = 500.0

    def __init__(self, seed: int, calm: bool = False, cells: bool = False):
        if calm and cells:
            raise ValueError("a family world is calm or cells, not both")
        p = draw_params(seed)
        self.cells = draw_cells(seed) if cells else None
        if calm:
            rng = np.random.default_rng([int(seed), CALM_STREAM])
            p = replace(p, peak=0.0 if rng.uniform() < CALM_STILL_FRACTION else float(rng.uniform(*CALM_PEAK)))
        if self.cells is not None:
            p = replace(p, peak=self.cells.peak)
        self.p = p
        self.calm = bool(calm)
        key = (self.p.seed, self.cells is not None)
        raw = _RAW_PEAKS.get(key)
        if raw is None:             # the unscaled flow depends on the seed (and cells) alone, not on the peak
            self._scale = 1.0
            raw = _RAW_PEAKS[key] = self._raw_peak()
        self._scale = self.p.peak / max(raw, 1e-9)
        self.peak_speed = self.p.peak
        self.params = {"family_seed": self.p.seed, "calm": self.calm,
                       **{k: v for k, v in asdict(self.p).items() if k != "seed"}}
        if self.cells is not None:
            self.params["cells"] = asdict(self.cells)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (0.0, self.p.width, 0.0, self.p.height)

    # ---- parts ----------------------------------------------------------------------
    def _breath(self, t):
        """The mean current's slow oscillation: its strength relative to the drawn one at time t."""
        p = self.p
        return 1.0 + p.mean_breath * np.sin(2 * np.pi * t / p.mean_period + p.mean_phase)

    def _mean(self, t):
        p = self.p
        s = p.mean_speed * self._breath(t)
        return s * np.cos(p.mean_dir), s * np.sin(p.mean_dir)

    def _cells_raw(self, x, y, t):
        """The lattice (unscaled peak 1) over the seed's mean current at ``mean_fraction`` of it."""
        c, p = self.cells, self.p
        ca, sa = np.cos(c.angle), np.sin(c.angle)
        xr = ca * (x - c.ox) + sa * (y - c.oy)                 # the lattice frame (x', y')
        yr = -sa * (x - c.ox) + ca * (y - c.oy)
        kx, ky = np.pi / c.lx, np.pi / c.ly
        amp = 1.0 / max(kx, ky)                               # |grad psi| <= A max(kx, ky) = 1
        ax = kx * (xr - c.wobble * np.sin(2 * np.pi * t / c.period + c.phase))
        dpx = amp * kx * np.cos(ax) * np.sin(ky * yr)          # d psi / dx'
        dpy = amp * ky * np.sin(ax) * np.cos(ky * yr)          # d psi / dy'
        # u = d psi / dy, v = -d psi / dx in the world frame (x' = c x + s y, y' = -s x + c y)
        u = dpx * sa + dpy * ca
        v = -(dpx * ca - dpy * sa)
        m = c.mean_fraction * self._breath(t)
        return u + m * np.cos(p.mean_dir), v + m * np.sin(p.mean_dir)

    def _raw(self, x, y, t):
        if self.cells is not None:
            return self._cells_raw(x, y, t)
        p = self.p
        mu, mv = self._mean(t)
        u = np.broadcast_to(np.asarray(mu, dtype=np.float64), x.shape).copy()
        v = np.broadcast_to(np.asarray(mv, dtype=np.float64), x.shape).copy()
        # vortices ride the (time-averaged) mean current, wrapped around the domain
        cu, cv = p.mean_speed * np.cos(p.mean_dir), p.mean_speed * np.sin(p.mean_dir)
        for x0, y0, rc, amp in p.vortices:
            vx = np.mod(x0 + cu * t, p.width)
            vy = np.mod(y0 + cv * t, p.height)
            dx = x - vx
            dy = y - vy
            dx -= p.width * np.round(dx / p.width)      # nearest periodic image
            dy -= p.height * np.round(dy / p.height)
            psi = amp * np.exp(-(dx * dx + dy * dy) / (rc * rc))
            u -= 2.0 * dy / (rc * rc) * psi      # u = d psi / dy
            v += 2.0 * dx / (rc * rc) * psi      # v = -d psi / dx
        for kx, ky, amp, om, ph in p.modes:
            c = amp * np.cos(kx * x + ky * y + om * t + ph)
            u += c * ky            # u = d psi / dy
            v -= c * kx            # v = -d psi / dx
        return u, v

    def _shore_distance(self, x, y):
        """Distance (m) to the nearest land, negative inside land (approximate for ellipses)."""
        p = self.p
        d = np.full(x.shape, np.inf)
        for cx, cy, a, b, ang in p.islands:
            c, s = np.cos(ang), np.sin(ang)
            lx = c * (x - cx) + s * (y - cy)
            ly = -s * (x - cx) + c * (y - cy)
            q = np.sqrt((lx / a) ** 2 + (ly / b) ** 2)
            d = np.minimum(d, (q - 1.0) * b)     # b <= a: a lower bound outside, exact on the shore
        if p.coast:
            edge, depth, waves = p.coast
            along = x if edge in (0, 1) else y
            line = depth + sum(amp * np.sin(k * along + ph) for amp, k, ph in waves)
            across = {0: y, 1: p.height - y, 2: x, 3: p.width - x}[edge]
            d = np.minimum(d, across - line)
        return d

    # ---- the flow interface -----------------------------------------------------------
    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        x, y = np.broadcast_arrays(x, y)
        t = np.broadcast_to(np.asarray(t, dtype=np.float64), x.shape)
        u, v = self._raw(x, y, t)
        d = self._shore_distance(x, y)
        k = self._scale * np.where(d > 0, 1.0 - np.exp(-(np.maximum(d, 0.0) / self.p.taper) ** 2), np.nan)
        return u * k, v * k

    def water(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        x, y = np.broadcast_arrays(x, y)
        return self._shore_distance(x, y) > 0

    def _raw_peak(self, n: int = 48) -> float:
        xs, ys = np.meshgrid(np.linspace(0, self.p.width, n), np.linspace(0, self.p.height, n))
        best = 0.0
        for t in np.linspace(0.0, 1250.0, 6):
            u, v = self.velocity(xs, ys, np.full(xs.shape, t))
            best = max(best, float(np.nanmax(np.hypot(u, v))) if np.isfinite(u).any() else 0.0)
        return best


def make_family_flow(spec: str) -> FamilyFlow:
    """``"family:SEED"``, ``"family:SEED:calm"`` or ``"family:SEED:cells"`` -> that world."""
    from .field import FlowError, parse_seed
    parts = str(spec).split(":")
    bad = (f"family flow must be 'family:SEED', 'family:SEED:calm' or 'family:SEED:cells' with an integer "
           f"SEED >= 0, got {spec!r}")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] not in ("calm", "cells")):
        raise FlowError(bad)
    variant = parts[2] if len(parts) == 3 else ""
    return FamilyFlow(parse_seed(parts[1], bad), calm=variant == "calm", cells=variant == "cells")
