"""Cylinder wakes computed by a D2Q9 lattice-Boltzmann solver (TRT collision).

Geometry (the paper's): a W x H = 300 m x 100 m channel, inflow from the west.
``single``: one cylinder at (W/5, H/2); ``double``: two at (W/5, H/3) and
(W/5, 2H/3); ``oscillating``: one at (W/5, H/2 + A sin(2 pi t / P)) with
A = H/6 and P = 500 control steps.

Lattice <-> SI mapping (defaults)
---------------------------------
* cell size ``dx = W / nx`` = 1 m (nx x ny = 300 x 100 cells);
* ``lattice_steps_per_control`` = 3 lattice steps per control step of
  ``control_dt`` = 0.5 s, so the lattice time step is ``dt_lat = 1/6`` s;
* velocity scale ``dx / dt_lat`` = 6 m/s per lattice unit: the inflow of
  ``inflow_speed`` = 0.5 m/s is ``u_lat`` = 0.0833 (Mach 0.14);
* the Reynolds number ``Re = U D / nu`` fixes the (eddy) viscosity
  ``nu = U D / Re`` in m^2/s; in lattice units ``nu_lat = u_lat D_lat / Re`` and the
  relaxation time is ``tau = 3 nu_lat + 1/2``.  These are "model" currents: the
  viscosity stands for an eddy viscosity, not water's molecular one.
* A drifter at about the inflow speed crosses 300 m in ~600 s = ~1200 control
  steps, the paper's measured drift time.

Boundaries: equilibrium velocity inlet (west), zero-gradient outflow (east),
periodic north/south (an infinite column of cylinders H apart: blockage D/H),
full-way bounce-back on the cylinder nodes with Ladd's moving-wall term for the
oscillating cylinder; nodes a moving cylinder uncovers restart at equilibrium
with the wall velocity.

Collision: two-relaxation-time (TRT) with magic parameter 1/4, which stays
stable at the small tau (about 0.525) these Reynolds numbers need on this grid,
down to :data:`MIN_STABLE_TAU`.  Measured on the shipped 300 x 100 channel
(full spin-up and 2000-step record, every 150 lattice steps checked): Re 150
(tau 0.5167) stable in all three layouts, Re 160 stable (single), Re 170
(tau 0.5147) blew up in all three late in the record, Re 200 and 250 during
the spin-up.  :class:`CylinderFlowConfig` therefore refuses a configuration
whose tau is below the bound, naming the largest Reynolds number its lattice
can take (150 on the shipped one; a finer lattice raises tau); simulate()
still raises FlowError if a run blows up.

Measured at the defaults (``scripts/flow_physics.py``)
-----------------------------------------------------
* single cylinder: shedding period 113.8 s (227.6 control steps), St = 0.176
  (unconfined 0.164 at Re 100, Williamson 1996; the 10 % blockage of the
  periodic channel raises it); peak speed 0.70 m/s; fluid mass within 1.8e-4.
* double cylinder: St = 0.205 (interacting wakes, gap 2.3 D); peak 0.78 m/s.
* oscillating cylinder: no lock-in.  The forcing (250 s) is at 0.46 of the
  natural shedding frequency; over 10 forcing periods the probe's dominant
  frequency is the forcing one, but only 63 % of its energy is at forcing
  harmonics, successive periods correlate at 0.35-0.51 and a non-harmonic
  component at 2.60 f_force persists: quasi-periodic.  Peak 0.93 m/s.
* passive drifter from x = 10 m (10 start heights x 5 seeded phases):
  mean 1152 control steps to cross the single-cylinder wake (median 1129,
  1072-1374), 1128 double, 1151 oscillating; the paper measured ~1200.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .field import FlowError
from .gridded import GriddedFlow

# D2Q9 velocities, weights and opposite directions
CX = np.array([0, 1, 0, -1, 0, 1, -1, -1, 1])
CY = np.array([0, 0, 1, 0, -1, 1, 1, -1, -1])
W = np.array([4 / 9] + [1 / 9] * 4 + [1 / 36] * 4)
OPP = np.array([0, 3, 4, 1, 2, 7, 8, 5, 6])
EAST = np.array([1, 5, 8])   # cx = +1
REST = np.array([0, 2, 4])   # cx = 0
WEST = np.array([3, 6, 7])   # cx = -1
# opposite pairs as contiguous blocks: (1, 2) <-> (3, 4) and (5, 6) <-> (7, 8)
_PAIRS = ((slice(1, 3), slice(3, 5)), (slice(5, 7), slice(7, 9)))

LAYOUTS = ("single", "double", "oscillating", "islands")
#: The smallest relaxation time the TRT solver is accepted at: Re 150's on the shipped lattice
#: (module docstring: its tau 0.5167 held in every layout, Re 170's 0.5147 blew up in every layout).
MIN_STABLE_TAU = 0.5 + 1.0 / 60.0
CACHE_VERSION = 1


@dataclass(frozen=True)
class CylinderFlowConfig:
    """Every parameter that defines a cached cylinder wake (SI unless noted)."""

    layout: str = "single"
    width: float = 300.0            # m
    height: float = 100.0           # m
    nx: int = 300                   # lattice cells along x
    ny: int = 100                   # lattice cells along y
    diameter: float = 10.0          # m
    reynolds: float = 100.0
    inflow_speed: float = 0.5       # m/s
    control_dt: float = 0.5         # s per control step
    lattice_steps_per_control: int = 3
    spinup_flowthroughs: float = 1.5  # domain lengths at the inflow speed before recording
    record_control_steps: int = 2000  # >= episode (1500) + start-phase window (500)
    record_every: int = 2           # control steps between stored frames
    osc_amplitude_frac: float = 1 / 6   # of H
    osc_period_steps: int = 500     # control steps
    # layout "islands": fixed circular islands (x m, y m, diameter m) anywhere in the channel, e.g. the
    # training wakes of khalasi_flow_sim.wake_family; ``diameter`` is then the Reynolds number's length.
    islands: tuple = ()

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        if (self.layout == "islands") != bool(self.islands):
            raise ValueError("layout 'islands' needs islands ((x, y, diameter), ...) and no other layout takes them")
        for isl in self.islands:
            if len(isl) != 3 or not (0 < isl[0] < self.width and 0 < isl[1] < self.height and isl[2] > 0):
                raise ValueError(f"island {isl!r} must be (x, y, diameter) inside the {self.width:g} x "
                                 f"{self.height:g} m channel with diameter > 0")
        if not 1 <= self.reynolds <= 1000:
            raise ValueError(f"reynolds {self.reynolds} out of the range this solver handles (1-1000)")
        if self.tau < MIN_STABLE_TAU - 1e-12:   # rounding must not refuse Re 150 itself
            raise ValueError(
                f"reynolds {self.reynolds:g} needs tau {self.tau:.4f} on this lattice ({self.dx:g} m cells, "
                f"D = {self.diameter / self.dx:g} cells, {self.dt_lattice:.4g} s steps), below {MIN_STABLE_TAU:.4f}, "
                f"where the solver blows up (measured: Re 170 blew up, 150 held on the shipped channel); "
                f"this lattice takes reynolds <= {self.max_stable_reynolds:.0f} (a finer one, more nx / ny, "
                "takes more)")
        if self.record_control_steps % self.record_every:
            raise ValueError("record_control_steps must be a multiple of record_every")

    # ---- derived lattice quantities -------------------------------------------------
    @property
    def dx(self) -> float:
        return self.width / self.nx

    @property
    def dt_lattice(self) -> float:
        return self.control_dt / self.lattice_steps_per_control

    @property
    def velocity_scale(self) -> float:
        """m/s per lattice velocity unit."""
        return self.dx / self.dt_lattice

    @property
    def u_lattice(self) -> float:
        return self.inflow_speed / self.velocity_scale

    @property
    def viscosity(self) -> float:
        """Kinematic (eddy) viscosity in m^2/s."""
        return self.inflow_speed * self.diameter / self.reynolds

    @property
    def max_stable_reynolds(self) -> float:
        """The largest Reynolds number whose tau on this lattice is :data:`MIN_STABLE_TAU`."""
        nu_min = (MIN_STABLE_TAU - 0.5) / 3.0 * self.dx ** 2 / self.dt_lattice
        return self.inflow_speed * self.diameter / nu_min

    @property
    def tau(self) -> float:
        nu_lat = self.viscosity * self.dt_lattice / self.dx ** 2
        return 3.0 * nu_lat + 0.5

    def cylinder_centres(self, t_control: float = 0.0) -> list[tuple[float, float]]:
        """Cylinder centres in metres at control-step time ``t_control``."""
        W_, H_ = self.width, self.height
        if self.layout == "single":
            return [(W_ / 5, H_ / 2)]
        if self.layout == "double":
            return [(W_ / 5, H_ / 3), (W_ / 5, 2 * H_ / 3)]
        if self.layout == "islands":
            return [(float(x), float(y)) for x, y, _ in self.islands]
        A = self.osc_amplitude_frac * H_
        return [(W_ / 5, H_ / 2 + A * np.sin(2 * np.pi * t_control / self.osc_period_steps))]

    def cylinder_diameters(self) -> list[float]:
        """Each cylinder's diameter (m), in the order of :meth:`cylinder_centres`."""
        if self.layout == "islands":
            return [float(d) for _, _, d in self.islands]
        return [self.diameter] * len(self.cylinder_centres(0.0))

    def cylinder_velocity(self, t_control: float) -> tuple[float, float]:
        """Wall velocity (m/s) of the cylinder(s) at control-step time ``t_control``."""
        if self.layout != "oscillating":
            return (0.0, 0.0)
        A = self.osc_amplitude_frac * self.height
        w = 2 * np.pi / (self.osc_period_steps * self.control_dt)
        return (0.0, A * w * np.cos(2 * np.pi * t_control / self.osc_period_steps))

    def key(self) -> str:
        fields = asdict(self)
        if not fields["islands"]:          # the named wakes keep the keys (and caches) they had before islands
            del fields["islands"]
        blob = json.dumps({"v": CACHE_VERSION, **fields}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _equilibrium(rho, ux, uy):
    cu = CX[:, None, None] * ux + CY[:, None, None] * uy
    usq = ux * ux + uy * uy
    return (W[:, None, None] * rho) * (1.0 + 3.0 * cu + 4.5 * cu * cu - 1.5 * usq)


class LatticeBoltzmann:
    """A compact D2Q9 TRT solver on an ny x nx grid (float32), state in ``f``."""

    def __init__(self, cfg: CylinderFlowConfig):
        self.cfg = cfg
        ny, nx = cfg.ny, cfg.nx
        self.y_idx, self.x_idx = np.mgrid[0:ny, 0:nx]
        self.xc = (self.x_idx + 0.5) * cfg.dx
        self.yc = (self.y_idx + 0.5) * cfg.dx
        u0 = cfg.u_lattice
        # A transverse kick in the near wake breaks the symmetry so shedding is
        # developed within the first flow-through instead of waiting for round-off.
        uy0 = np.zeros_like(self.xc)
        for (cx, cy), d in zip(cfg.cylinder_centres(0.0), cfg.cylinder_diameters()):
            box = (self.xc > cx) & (self.xc < cx + 4 * d) & (np.abs(self.yc - cy) < d)
            uy0[box] = 0.3 * u0
        self.f = _equilibrium(np.ones((ny, nx)), np.full((ny, nx), u0), uy0).astype(np.float32)
        self.f_in = _equilibrium(np.ones((ny, 1)), np.full((ny, 1), u0), np.zeros((ny, 1))).astype(np.float32)
        tau_p = cfg.tau
        tau_m = 0.5 + 0.25 / (tau_p - 0.5)
        self.om_p = np.float32(1.0 / tau_p)
        self.om_m = np.float32(1.0 / tau_m)
        self.step_count = 0
        self.solid = self._mask(0.0)
        self.w32 = W.astype(np.float32)[:, None, None]
        self.cx32 = CX.astype(np.float32)[:, None, None]
        self.cy32 = CY.astype(np.float32)[:, None, None]

    def _mask(self, t_control: float) -> np.ndarray:
        m = np.zeros(self.xc.shape, dtype=bool)
        for (cx, cy), d in zip(self.cfg.cylinder_centres(t_control), self.cfg.cylinder_diameters()):
            r = d / 2
            dy = self.yc - cy
            dy -= self.cfg.height * np.round(dy / self.cfg.height)  # periodic in y
            m |= (self.xc - cx) ** 2 + dy ** 2 <= r * r
        return m

    def macroscopic(self):
        f = self.f
        rho = f.sum(axis=0)
        ux = (f[1] + f[5] + f[8] - f[3] - f[6] - f[7]) / rho
        uy = (f[2] + f[5] + f[6] - f[4] - f[7] - f[8]) / rho
        return rho, ux, uy

    def probe_velocity(self, j: int, i: int) -> tuple[np.float32, np.float32]:
        """Lattice (ux, uy) at node (j, i), bit-identical to :meth:`macroscopic` there.

        The density is summed in index order like the axis-0 reduction (numpy's
        pairwise sum of a 1D vector would round differently).
        """
        f = [np.float32(v) for v in self.f[:, j, i]]
        rho = f[0]
        for k in range(1, 9):
            rho = rho + f[k]
        ux = (f[1] + f[5] + f[8] - f[3] - f[6] - f[7]) / rho
        uy = (f[2] + f[5] + f[6] - f[4] - f[7] - f[8]) / rho
        return ux, uy

    def _buffers(self):
        """Work arrays reused by :meth:`step`."""
        if getattr(self, "_buf", None) is None:
            ny, nx = self.cfg.ny, self.cfg.nx
            z = lambda *lead: np.empty((*lead, ny, nx), dtype=np.float32)
            self._buf = {"rho": z(), "ux": z(), "uy": z(), "usq": z(), "t2": z(), "feq": z(9), "post": z(9),
                         "cu": z(2), "q": z(2), "a": z(2), "b": z(2), "c": z(2)}
            self._c_p = np.float32(self.om_p * 0.5)
            self._c_m = np.float32(self.om_m * 0.5)
        return self._buf

    def _stream(self, post: np.ndarray, out: np.ndarray) -> None:
        """``out[i] = np.roll(post[i], (CY[i], CX[i]), axis=(0, 1))`` by slice copies."""
        out[0] = post[0]
        fwd = [(slice(0, -1), slice(1, None)), (slice(-1, None), slice(0, 1))]   # shift +1
        bwd = [(slice(1, None), slice(0, -1)), (slice(0, 1), slice(-1, None))]   # shift -1
        still = [(slice(None), slice(None))]
        for i in range(1, 9):
            src, dst = post[i], out[i]
            ys = still if CY[i] == 0 else (fwd if CY[i] == 1 else bwd)
            xs = still if CX[i] == 0 else (fwd if CX[i] == 1 else bwd)
            for sy, ty in ys:
                for sx, tx in xs:
                    dst[ty, tx] = src[sy, sx]

    def step(self):
        """One collide-and-stream step.

        Bit-identical to the straightforward formulation (kept in
        ``tests/test_flows.py`` as the reference and compared there), but about
        1.5x faster: buffers are reused, and the TRT parts and the equilibrium
        are computed once per opposite pair (i, opp(i)) using the exact float
        identities ``c_opp . u = -(c_i . u)``, ``A_opp = A_i``, ``B_opp = -B_i``.
        """
        cfg = self.cfg
        t_control = self.step_count / cfg.lattice_steps_per_control
        moving = cfg.layout == "oscillating"
        if moving:
            new_solid = self._mask(t_control)
            uw = cfg.cylinder_velocity(t_control)[1] / cfg.velocity_scale
            uncovered = self.solid & ~new_solid
            if uncovered.any():
                feq0 = _equilibrium(np.ones(1), np.zeros(1), np.full(1, uw)).reshape(9).astype(np.float32)
                self.f[:, uncovered] = feq0[:, None]
            self.solid = new_solid
        else:
            uw = 0.0
        b = self._buffers()
        f = self.f
        # outflow: the unknown (west-moving) populations copy the neighbour column
        f[WEST, :, -1] = f[WEST, :, -2]
        rho, ux, uy, usq, t2 = b["rho"], b["ux"], b["uy"], b["usq"], b["t2"]
        f.sum(axis=0, out=rho)
        np.add(f[1], f[5], out=ux); ux += f[8]; ux -= f[3]; ux -= f[6]; ux -= f[7]; ux /= rho
        np.add(f[2], f[5], out=uy); uy += f[6]; uy -= f[4]; uy -= f[7]; uy -= f[8]; uy /= rho
        # velocity inlet (Zou-He style): density from the known populations,
        # the unknown east-moving ones by non-equilibrium bounce-back
        u0 = np.float32(cfg.u_lattice)
        ux[:, 0] = u0
        uy[:, 0] = 0.0
        rho[:, 0] = (f[REST, :, 0].sum(axis=0) + 2.0 * f[WEST, :, 0].sum(axis=0)) / (1.0 - u0)
        np.multiply(ux, ux, out=usq)
        np.multiply(uy, uy, out=t2)
        usq += t2
        np.multiply(1.5, usq, out=usq)          # 1.5 |u|^2
        feq, cu, q, tmp = b["feq"], b["cu"], b["q"], b["a"]
        # equilibrium feq_i = (w_i rho) (((1 + 3 cu) + 4.5 cu cu) - 1.5 usq), left to right
        np.subtract(1.0, usq, out=feq[0])       # (1 + 3*0) + 4.5*0*0 == 1 exactly
        feq[0] *= self.w32[0] * rho
        for p, n in _PAIRS:
            np.multiply(self.cx32[p], ux, out=cu)
            np.multiply(self.cy32[p], uy, out=tmp)
            cu += tmp
            np.multiply(4.5, cu, out=q)
            q *= cu
            np.multiply(3.0, cu, out=tmp)
            np.add(1.0, tmp, out=feq[p])
            np.subtract(1.0, tmp, out=feq[n])   # 1 + 3 (-cu) == 1 - 3 cu exactly
            for k in (p, n):
                feq[k] += q
                feq[k] -= usq
                np.multiply(self.w32[k], rho, out=tmp)
                feq[k] *= tmp
        f[EAST, :, 0] = feq[EAST, :, 0] + f[OPP[EAST], :, 0] - feq[OPP[EAST], :, 0]
        post, a, bb, c = b["post"], b["a"], b["b"], b["c"]
        # TRT: post_i = (f_i - c_p A_i) - c_m B_i with A_i = (f_i + f_opp) - (feq_i + feq_opp),
        # B_i = (f_i - f_opp) - (feq_i - feq_opp); A_opp = A_i and B_opp = -B_i exactly, B_0 = 0.
        np.add(f[0], f[0], out=post[0])
        np.add(feq[0], feq[0], out=t2)
        post[0] -= t2
        post[0] *= self._c_p
        np.subtract(f[0], post[0], out=post[0])
        for p, n in _PAIRS:
            np.add(f[p], f[n], out=a)
            np.add(feq[p], feq[n], out=c)
            a -= c
            a *= self._c_p
            np.subtract(f[p], f[n], out=bb)
            np.subtract(feq[p], feq[n], out=c)
            bb -= c
            bb *= self._c_m
            np.subtract(f[p], a, out=post[p])
            post[p] -= bb
            np.subtract(f[n], a, out=post[n])
            post[n] += bb
        # full-way bounce-back on the cylinder nodes (Ladd's term for a moving wall)
        s = self.solid
        bounced = f[:, s][OPP]
        if moving and uw != 0.0:
            bounced = bounced + (6.0 * W * CY * uw).astype(np.float32)[:, None]
        post[:, s] = bounced
        self._stream(post, f)
        self.step_count += 1

    def velocity_si(self):
        """(ux, uy) in m/s with NaN on solid nodes."""
        _, ux, uy = self.macroscopic()
        s = self.cfg.velocity_scale
        ux = ux * s
        uy = uy * s
        ux[self.solid] = np.nan
        uy[self.solid] = np.nan
        return ux, uy


def cache_dir() -> Path:
    return Path(os.environ.get("KHALASI_CACHE", Path.home() / ".cache" / "khalasi"))


def simulate(cfg: CylinderFlowConfig, progress: bool = True, probe=None):
    """Spin up, then record ``record_control_steps`` control steps of the wake.

    Returns ``(u, v, info)`` with u, v float16 arrays (n_frames, ny, nx) in m/s
    and ``info`` holding the probe signal (transverse velocity 2 D behind the
    first cylinder at every lattice step of the record), the mass on the fluid
    nodes and the count of non-finite fluid values at every stored frame.
    Raises FlowError if the solver blows up.
    """
    from tqdm import tqdm

    lbm = LatticeBoltzmann(cfg)
    lps = cfg.lattice_steps_per_control
    n_spin = int(round(cfg.spinup_flowthroughs * cfg.nx / cfg.u_lattice / lps)) * lps
    n_rec = cfg.record_control_steps * lps
    every = cfg.record_every * lps
    n_frames = cfg.record_control_steps // cfg.record_every + 1
    u = np.empty((n_frames, cfg.ny, cfg.nx), dtype=np.float16)
    v = np.empty_like(u)
    cx, cy = cfg.cylinder_centres(0.0)[0]
    if probe is None:             # 2 D behind the first cylinder, on its axis (the named wakes': mid-channel)
        probe = (cx + 2 * cfg.cylinder_diameters()[0], cy if cfg.layout == "islands" else cfg.height / 2)
    pi = int(probe[0] / cfg.dx)
    pj = int(probe[1] / cfg.dx)
    probe_sig = np.empty(n_rec + 1, dtype=np.float64)
    mass = []
    nan_fluid = []
    bar = tqdm(total=n_spin + n_rec, desc=f"LBM {cfg.layout} wake", unit="step", disable=not progress,
               mininterval=0.5)
    # Spin-up uses the same clock as the record so the oscillating cylinder's
    # phase is continuous; the record's time 0 is the end of the spin-up.
    for _ in range(n_spin):
        lbm.step()
        bar.update()
    k = 0
    for n in range(n_rec + 1):
        if n % every == 0:
            ux, uy = lbm.velocity_si()
            u[k] = ux
            v[k] = uy
            k += 1
            fluid = ~lbm.solid
            mass.append(float(lbm.f[:, fluid].sum(dtype=np.float64)))
            nan_fluid.append(int(np.count_nonzero(~(np.isfinite(ux[fluid]) & np.isfinite(uy[fluid])))))
            if nan_fluid[-1]:
                bar.close()
                raise FlowError(f"lattice Boltzmann {cfg.layout} wake blew up: {nan_fluid[-1]} fluid nodes are "
                                f"not finite at record step {n} (tau={cfg.tau:.4f}, u_lattice={cfg.u_lattice:.4f})")
        probe_sig[n] = lbm.probe_velocity(pj, pi)[1] * cfg.velocity_scale
        if n < n_rec:
            lbm.step()
            bar.update()
    bar.close()
    info = {"probe": probe_sig, "probe_dt": cfg.dt_lattice, "mass": np.array(mass),
            "nan_fluid": np.array(nan_fluid), "spinup_steps": n_spin, "phase_offset_steps": n_spin // lps}
    return u, v, info


class CylinderFlow(GriddedFlow):
    """A cached lattice-Boltzmann cylinder wake behind the flow interface.

    Time ``t = 0`` is the first recorded frame; the record covers
    ``record_control_steps * control_dt`` seconds.  ``phase_period`` (the start
    phase window) is the record length minus a full 1500-step episode.
    """

    def __init__(self, cfg: CylinderFlowConfig, *, progress: bool = True, use_cache: bool = True,
                 episode_steps: int = 1500):
        self.cfg = cfg
        path = cache_dir() / f"cylinder_{cfg.layout}_{cfg.key()}.npz"
        u = v = info = None
        if use_cache and path.exists():
            try:
                with np.load(path) as data:
                    u, v = data["u"], data["v"]
                    info = {k: (data[k].item() if data[k].ndim == 0 else data[k])
                            for k in data.files if k not in ("u", "v", "config")}
                if u.shape != (cfg.record_control_steps // cfg.record_every + 1, cfg.ny, cfg.nx):
                    raise ValueError("cache shape does not match its config")
            except Exception:  # noqa: BLE001 - a truncated or foreign cache file is rebuilt, not trusted
                u = v = info = None
        self.from_cache = u is not None
        if u is None:
            u, v, info = simulate(cfg, progress=progress)
            if use_cache:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
                np.savez(tmp, u=u, v=v, config=json.dumps(asdict(cfg)), **info)
                os.replace(tmp, path)
        self.info = info
        self.cache_path = path
        record_s = cfg.record_control_steps * cfg.control_dt
        params = {**asdict(cfg), "viscosity": cfg.viscosity, "tau": cfg.tau, "u_lattice": cfg.u_lattice}
        super().__init__(u, v, (0.0, cfg.width, 0.0, cfg.height), cfg.record_every * cfg.control_dt,
                         loop=False, params=params,
                         phase_period=max(record_s - episode_steps * cfg.control_dt, 0.0))

    @property
    def reynolds(self) -> float:
        return self.cfg.reynolds

    @property
    def diameter(self) -> float:
        return self.cfg.diameter

    def water(self, x, y):
        """The chart: outside every cylinder; for the oscillating one, outside all it ever covers.

        The moving cylinder sweeps a stadium (its disc slid along its vertical
        path), which a static chart marks as not navigable.  The lattice's solid
        nodes and the bilinear read beside them reach up to ~1.5 cells past the
        disc, so the chart keeps that margin: charted water always has a flow.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        cfg = self.cfg
        margin = 1.5 * cfg.dx
        if cfg.layout == "oscillating":
            r = 0.5 * cfg.diameter + margin
            cx, cy = cfg.cylinder_centres(0.0)[0]
            amp = cfg.osc_amplitude_frac * cfg.height
            dy = np.maximum(np.abs(y - cy) - amp, 0.0)
            return np.hypot(x - cx, dy) > r
        wet = np.ones(np.broadcast(x, y).shape, dtype=bool)
        for (cx, cy), d in zip(cfg.cylinder_centres(0.0), cfg.cylinder_diameters()):
            wet &= np.hypot(x - cx, y - cy) > 0.5 * d + margin
        return wet

    @property
    def inflow_speed(self) -> float:
        return self.cfg.inflow_speed

    @property
    def control_dt(self) -> float:
        return self.cfg.control_dt
