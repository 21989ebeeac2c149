"""Tests of khalasi_flow_sim: LBM wakes, gyres, NetCDF currents, the flow interface and the plot command.

The LBM physics tests use a small channel (150 x 100 cells, 150 m x 100 m) at
the shipped lattice resolution (1 m cells, D = 10 cells, so the same tau and
Mach number) and blockage (D/H = 0.1), with a shorter record, so they take
seconds; the shipped 300 m channel's numbers come from
``scripts/flow_physics.py``.  Every test that builds a wake points
``$KHALASI_CACHE`` at a temporary folder.
"""
from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from khalasi_flow_sim import (CylinderFlowConfig, FlowError, FlowField, GyreFlow, check_flow,
                              inside, make_flow, peak_speed, phase_period)
from ocean_data import OCEAN, needs_ocean
from khalasi_flow_sim.lbm import (CX, CY, EAST, MIN_STABLE_TAU, OPP, REST, W, WEST, LatticeBoltzmann, _equilibrium,
                                  simulate)

SMALL = dict(width=150.0, height=100.0, nx=150, ny=100, diameter=10.0)
# Re 60: a 6-cell cylinder at Re 100 would need tau 0.515, below the solver's MIN_STABLE_TAU
TINY = dict(width=48.0, height=24.0, nx=48, ny=24, diameter=6.0, reynolds=60.0, spinup_flowthroughs=0.05,
            record_control_steps=12, record_every=2)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("KHALASI_CACHE", str(d))
    return d


# ---- helpers to measure a probe signal ---------------------------------------------------------
def zero_crossing_period(x, dt):
    """Mean period between linearly interpolated upward zero crossings, and the periods."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    s = np.signbit(x)
    i = np.where(s[:-1] & ~s[1:])[0]
    tc = (i - x[i] / (x[i + 1] - x[i])) * dt
    per = np.diff(tc)
    return float(per.mean()), per


def fft_peak(x, dt, pad=2 ** 20):
    """Frequency of the largest peak of a zero-padded Hann spectrum (parabolic refinement)."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    X = np.abs(np.fft.rfft(x * np.hanning(len(x)), pad))
    k = int(np.argmax(X[1:-1])) + 1
    a, b, c = np.log(X[k - 1:k + 2])
    return (k + 0.5 * (a - c) / (a - 2 * b + c)) / pad / dt


# ---- LBM: the optimised step is the straightforward one -----------------------------------------
def reference_step(lb: LatticeBoltzmann) -> None:
    """The straightforward TRT step (the solver's first version), kept as the reference."""
    cfg = lb.cfg
    t_control = lb.step_count / cfg.lattice_steps_per_control
    moving = cfg.layout == "oscillating"
    if moving:
        new_solid = lb._mask(t_control)
        uw = cfg.cylinder_velocity(t_control)[1] / cfg.velocity_scale
        uncovered = lb.solid & ~new_solid
        if uncovered.any():
            feq = _equilibrium(np.ones(1), np.zeros(1), np.full(1, uw)).reshape(9).astype(np.float32)
            lb.f[:, uncovered] = feq[:, None]
        lb.solid = new_solid
    else:
        uw = 0.0
    f = lb.f
    f[WEST, :, -1] = f[WEST, :, -2]
    rho, ux, uy = lb.macroscopic()
    u0 = np.float32(cfg.u_lattice)
    ux[:, 0] = u0
    uy[:, 0] = 0.0
    rho[:, 0] = (f[REST, :, 0].sum(axis=0) + 2.0 * f[WEST, :, 0].sum(axis=0)) / (1.0 - u0)
    cu = lb.cx32 * ux + lb.cy32 * uy
    usq = ux * ux + uy * uy
    feq = (lb.w32 * rho) * (1.0 + 3.0 * cu + 4.5 * cu * cu - 1.5 * usq)
    f[EAST, :, 0] = feq[EAST, :, 0] + f[OPP[EAST], :, 0] - feq[OPP[EAST], :, 0]
    f_opp = f[OPP]
    feq_opp = feq[OPP]
    post = f - lb.om_p * 0.5 * ((f + f_opp) - (feq + feq_opp)) - lb.om_m * 0.5 * ((f - f_opp) - (feq - feq_opp))
    s = lb.solid
    bounced = f_opp[:, s]
    if moving and uw != 0.0:
        bounced = bounced + (6.0 * W * CY * uw).astype(np.float32)[:, None]
    post[:, s] = bounced
    for i in range(1, 9):
        post[i] = np.roll(post[i], (CY[i], CX[i]), axis=(0, 1))
    lb.f = post
    lb.step_count += 1


@pytest.mark.parametrize("layout", ["single", "double", "oscillating"])
def test_optimised_lbm_step_is_bit_identical_to_the_reference(layout):
    cfg = CylinderFlowConfig(layout=layout, width=60.0, height=40.0, nx=60, ny=40, diameter=8.0,
                             osc_period_steps=200)
    a, b = LatticeBoltzmann(cfg), LatticeBoltzmann(cfg)
    for _ in range(150):
        reference_step(a)
        b.step()
    assert np.isfinite(b.f).all()
    assert np.array_equal(a.f, b.f)
    assert np.array_equal(a.solid, b.solid)
    j, i = 20, 30
    _, ux, uy = b.macroscopic()
    assert b.probe_velocity(j, i) == (ux[j, i], uy[j, i])


# ---- LBM physics on the small channel ------------------------------------------------------------
@pytest.fixture(scope="module")
def single_wake():
    cfg = CylinderFlowConfig(layout="single", record_control_steps=1200, record_every=10, **SMALL)
    u, v, info = simulate(cfg, progress=False)
    return cfg, u, v, info


def test_single_cylinder_strouhal_number_in_published_range(single_wake):
    """St = f D / U of the shedding, from the probe 2 D behind the cylinder.

    Published: unconfined St = 0.164 at Re = 100 (Williamson 1996, St =
    -3.3265/Re + 0.1816 + 1.6e-4 Re), 0.16-0.19 over Re 80-200.  Ours is
    confined: the channel is periodic in y with one cylinder per H = 10 D
    (blockage 0.1), and confinement accelerates the flow past the cylinder and
    raises St by several percent (e.g. Behr et al. 1995; Sahin & Owens 2004);
    the 10-cell staircase cylinder adds a few percent of uncertainty on its
    effective diameter, and this short test channel's outflow at 12 D adds
    some more.  We accept 0.16 <= St <= 0.20: never below the unconfined
    value, at most ~20 % above it.  Measured: 0.176 in the shipped 300 m
    channel (scripts/flow_physics.py), about 0.187 here.  The period comes
    from interpolated zero crossings over ~5 periods (resolution far below the
    1/T = 0.0017 Hz of a plain FFT of this record); a zero-padded,
    parabola-refined FFT peak must agree within 2 %.
    """
    cfg, _, _, info = single_wake
    period, periods = zero_crossing_period(info["probe"], info["probe_dt"])
    st = cfg.diameter / (period * cfg.inflow_speed)
    assert len(periods) >= 4
    assert np.std(periods) < 0.03 * period          # developed, regular shedding
    assert 0.16 <= st <= 0.20, st
    st_fft = fft_peak(info["probe"], info["probe_dt"]) * cfg.diameter / cfg.inflow_speed
    assert abs(st_fft - st) < 0.02 * st
    assert np.std(info["probe"]) > 0.05 * cfg.inflow_speed  # shedding, not a steady wake


def test_mass_stays_in_a_tight_band_over_the_record(single_wake):
    _, _, _, info = single_wake
    mass = info["mass"]
    assert len(mass) >= 100
    assert np.ptp(mass) / np.mean(mass) < 2e-3     # measured ~5e-4 here, ~2e-4 in the shipped channel
    # no drift: the last tenth of the record is within the band of the first
    first, last = mass[: len(mass) // 10], mass[-(len(mass) // 10):]
    assert abs(last.mean() - first.mean()) / first.mean() < 1e-3


def test_no_nan_in_fluid_cells_and_nan_exactly_on_the_cylinder(single_wake):
    cfg, u, v, info = single_wake
    mask = LatticeBoltzmann(cfg).solid
    assert mask.sum() > 50
    assert not info["nan_fluid"].any()
    assert np.array_equal(np.isnan(u), np.broadcast_to(mask, u.shape))
    assert np.array_equal(np.isnan(v), np.broadcast_to(mask, v.shape))
    speed = np.hypot(u[:, ~mask].astype(np.float32), v[:, ~mask].astype(np.float32))
    assert speed.max() < 3 * cfg.inflow_speed      # no blow-up


def test_a_reynolds_number_the_lattice_cannot_solve_is_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"reynolds 250 needs tau 0\.5100.*takes reynolds <= 150"):
        make_flow("single_cylinder", reynolds=250, progress=False)
    assert CylinderFlowConfig(reynolds=150).tau == pytest.approx(MIN_STABLE_TAU)   # the largest it takes
    # a finer lattice raises tau, so it takes a higher Reynolds number
    fine = CylinderFlowConfig(nx=600, ny=200, lattice_steps_per_control=6, reynolds=250)
    assert fine.tau > MIN_STABLE_TAU and fine.max_stable_reynolds > 250


def test_a_blow_up_raises_flow_error():
    # tau = 0.5125 at this resolution is below what the solver keeps stable; the config refuses it,
    # so step past the check to see simulate()'s own detector fire
    cfg = CylinderFlowConfig(width=150.0, height=50.0, nx=150, ny=50, diameter=5.0, record_control_steps=800,
                             record_every=10, reynolds=50.0)
    object.__setattr__(cfg, "reynolds", 100.0)
    assert cfg.tau < MIN_STABLE_TAU
    with pytest.raises(FlowError, match="blew up"):
        with np.errstate(all="ignore"):
            simulate(cfg, progress=False)


@pytest.mark.slow
def test_oscillating_cylinder_wake_does_not_lock_in():
    """Lock-in of the oscillating cylinder's wake to its 500-step forcing.

    The forcing (A = H/6 = 1.67 D, period 500 control steps = 250 s,
    f = 0.004 Hz) is at 0.46 of the natural shedding frequency (0.0088 Hz
    in the shipped channel), outside the lock-in band near f0 (and 2 f0).
    Measured in the shipped channel over 10 forcing periods
    (scripts/flow_physics.py): the probe's dominant frequency is the forcing
    frequency (the cylinder sweeps past the probe), but only ~63 % of the
    probe energy is at forcing harmonics and successive forcing periods
    correlate at only 0.35-0.51: a non-harmonic component at 2.60 f_force
    (1.18 f0) persists, so the wake is quasi-periodic, not locked in.  Here,
    on the small channel over 3 periods, the same test: dominant peak within
    the FFT's resolution of f_force, harmonic share well below 1.
    """
    cfg = CylinderFlowConfig(layout="oscillating", record_control_steps=1500, record_every=50, **SMALL)
    _, _, info = simulate(cfg, progress=False)
    x, dt = info["probe"], info["probe_dt"]
    f_force = 1.0 / (cfg.osc_period_steps * cfg.control_dt)
    resolution = 1.0 / (len(x) * dt)
    assert abs(fft_peak(x, dt) - f_force) < 1.5 * resolution
    spp = int(round(cfg.osc_period_steps * cfg.control_dt / dt))
    m = len(x) // spp
    seg = x[: m * spp] - np.mean(x[: m * spp])
    energy = np.abs(np.fft.rfft(seg)) ** 2
    share = energy[::m].sum() / energy.sum()
    assert 0.2 < share < 0.85, share                 # measured ~0.52 here, ~0.63 in the shipped channel
    assert not info["nan_fluid"].any()


# ---- cache ---------------------------------------------------------------------------------------
def test_cache_is_keyed_by_every_parameter(cache):
    a = make_flow("single_cylinder", progress=False, **TINY)
    assert not a.from_cache and a.cache_path.exists() and a.cache_path.parent == cache
    b = make_flow("single_cylinder", progress=False, **TINY)
    assert b.from_cache and b.cache_path == a.cache_path
    assert np.array_equal(a.u, b.u, equal_nan=True) and np.array_equal(a.v, b.v, equal_nan=True)
    assert np.array_equal(a.info["probe"], b.info["probe"])
    c = make_flow("single_cylinder", progress=False, **{**TINY, "reynolds": 90.0})
    assert not c.from_cache and c.cache_path != a.cache_path
    assert not np.array_equal(a.u, c.u, equal_nan=True)
    cfg = CylinderFlowConfig(**TINY)
    for changed in (replace(cfg, inflow_speed=0.4), replace(cfg, layout="double"), replace(cfg, record_every=3 * 2),
                    replace(cfg, osc_period_steps=400)):
        assert changed.key() != cfg.key()
    # a truncated cache file is rebuilt, not trusted
    a.cache_path.write_bytes(a.cache_path.read_bytes()[:1000])
    d = make_flow("single_cylinder", progress=False, **TINY)
    assert not d.from_cache
    assert np.array_equal(a.u, d.u, equal_nan=True)
    assert sorted(p.name for p in cache.iterdir()) == sorted({a.cache_path.name, c.cache_path.name})


def test_cylinder_flow_exposes_its_physics_parameters(cache):
    f = make_flow("double_cylinder", progress=False, **TINY)
    assert f.reynolds == TINY.get("reynolds", 100.0)
    assert f.diameter == 6.0 and f.inflow_speed == 0.5
    p = f.params
    assert p["reynolds"] == 60.0 and p["diameter"] == 6.0 and p["inflow_speed"] == 0.5
    assert p["viscosity"] == pytest.approx(0.5 * 6.0 / 60.0)
    assert f.bounds == (0.0, 48.0, 0.0, 24.0)
    u, v = f.velocity(np.array([9.6, 9.6]), np.array([8.0, 16.0]), 0.0)   # the two cylinder centres
    assert np.isnan(u).all() and np.isnan(v).all()
    u, v = f.velocity(np.array([1.0]), np.array([1.0]), 0.0)
    assert np.isfinite(u).all() and u[0] == pytest.approx(0.5, abs=0.1)


# ---- gyres ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,size", [("double_gyre", (300.0, 150.0)), ("quad_gyre", (150.0, 150.0))])
def test_gyre_geometry_scaling_and_peak_speed(name, size):
    g = make_flow(name)
    assert isinstance(g, GyreFlow)
    assert g.bounds == (0.0, size[0], 0.0, size[1])
    assert g.phase_period == 250.0 and g.peak_speed == 0.8
    x, y = np.meshgrid(np.linspace(0, size[0], 241), np.linspace(0, size[1], 121))
    speeds = [np.nanmax(np.hypot(*g.velocity(x, y, t))) for t in np.linspace(0.0, 250.0, 41)]
    assert max(speeds) <= 0.8 * (1 + 1e-9)
    assert max(speeds) > 0.8 * 0.999
    # time-periodic with the 250 s period, and different in between
    u0, v0 = g.velocity(x, y, 30.0)
    u1, v1 = g.velocity(x, y, 280.0)
    np.testing.assert_allclose(u0, u1, atol=1e-12)
    np.testing.assert_allclose(v0, v1, atol=1e-12)
    _, v_east = g.velocity(x, y, 62.5)     # sin(w t) = +1: cell boundaries pushed one way
    _, v_west = g.velocity(x, y, 187.5)    # sin(w t) = -1: the other
    assert np.nanmax(np.abs(v_east - v_west)) > 0.3
    assert make_flow(name, peak_speed=0.5).peak_speed == 0.5
    assert make_flow(name, peak_speed=0.5).amplitude == pytest.approx(g.amplitude * 0.5 / 0.8)


@pytest.mark.parametrize("name", ["double_gyre", "quad_gyre"])
def test_gyre_is_divergence_free_and_velocity_is_the_stream_function_curl(name):
    g = make_flow(name)
    rng = np.random.default_rng(3)
    x0, x1, y0, y1 = g.bounds
    h = 1e-3
    x = rng.uniform(x0 + 2 * h, x1 - 2 * h, 2000)
    y = rng.uniform(y0 + 2 * h, y1 - 2 * h, 2000)
    t = rng.uniform(0.0, 500.0, 2000)
    u, v = g.velocity(x, y, t)
    dudx = (g.velocity(x + h, y, t)[0] - g.velocity(x - h, y, t)[0]) / (2 * h)
    dvdy = (g.velocity(x, y + h, t)[1] - g.velocity(x, y - h, t)[1]) / (2 * h)
    grad_scale = np.max(np.abs(dudx))
    assert grad_scale > 1e-3                           # the test is not trivially zero
    assert np.max(np.abs(dudx + dvdy)) < 1e-6 * grad_scale
    dpsidy = (g.stream_function(x, y + h, t) - g.stream_function(x, y - h, t)) / (2 * h)
    dpsidx = (g.stream_function(x + h, y, t) - g.stream_function(x - h, y, t)) / (2 * h)
    np.testing.assert_allclose(u, -dpsidy, rtol=0, atol=1e-7)
    np.testing.assert_allclose(v, dpsidx, rtol=0, atol=1e-7)


def test_gyre_is_nan_outside_and_rejects_bad_parameters():
    g = make_flow("double_gyre")
    u, v = g.velocity(np.array([-1.0, 301.0, 100.0, np.nan]), np.array([50.0, 50.0, 151.0, 50.0]), 0.0)
    assert np.isnan(u).all() and np.isnan(v).all()
    assert g.velocity(np.zeros((3, 4)) + 10, np.zeros((3, 4)) + 10, np.zeros((3, 4)))[0].shape == (3, 4)
    with pytest.raises(FlowError):
        GyreFlow.named("triple_gyre")
    with pytest.raises(FlowError, match="peak_speed"):
        make_flow("quad_gyre", peak_speed=-1.0)


# ---- the interface with a user's own flow ---------------------------------------------------------
class Swirl:
    """A user's own flow: a solid-body vortex in a 40 m box with a dry island, nothing else."""

    bounds = (0.0, 40.0, 0.0, 40.0)

    def velocity(self, x, y, t):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        w = 0.01 * (1 + 0.5 * np.sin(2 * np.pi * np.asarray(t) / 100.0))
        u, v = -w * (y - 20.0), w * (x - 20.0)
        dry = np.hypot(x - 30.0, y - 30.0) < 3.0
        out = ~((x >= 0) & (x <= 40) & (y >= 0) & (y <= 40))
        return np.where(dry | out, np.nan, u), np.where(dry | out, np.nan, v)


def test_a_user_defined_flow_works_with_the_interface_helpers(tmp_path):
    from khalasi_flow_sim.plot import render

    flow = Swirl()
    assert isinstance(flow, FlowField)
    check_flow(flow)
    assert phase_period(flow) == 0.0
    # no peak_speed attribute: sampled; the corners are 20 sqrt(2) m from the centre
    assert peak_speed(flow, t=25.0) == pytest.approx(0.015 * 20 * np.sqrt(2), rel=1e-3)
    assert inside(flow, np.array([0.0, 40.0, 41.0]), np.array([0.0, 40.0, 1.0])).tolist() == [True, True, False]
    out = render(flow, tmp_path / "swirl.png", t=25.0, field="vorticity", n=80)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    class NoVelocity:
        bounds = (0, 1, 0, 1)

    class BadBounds(Swirl):
        bounds = (0.0, -1.0, 0.0, 1.0)

    for bad in (NoVelocity(), BadBounds()):
        with pytest.raises(FlowError):
            check_flow(bad)


@pytest.mark.parametrize("loop", [False, True])
def test_velocity_on_grid_is_bit_identical_to_sampling_the_meshgrid(loop):
    from khalasi_flow_sim.field import velocity_on_grid
    from khalasi_flow_sim.gridded import GriddedFlow

    rng = np.random.default_rng(3)
    u = rng.normal(size=(5, 12, 20)).astype(np.float32)
    v = rng.normal(size=(5, 12, 20)).astype(np.float32)
    u[:, 4:6, 7:9] = np.nan                                     # a dry block moving through the record
    v[2, 0, 0] = np.nan
    flow = GriddedFlow(u, v, (0.0, 40.0, -6.0, 18.0), 2.0, loop=loop)
    xs = np.linspace(-1.0, 41.0, 57)                            # past both bounds: NaN there
    ys = np.linspace(-6.0, 18.0, 31)
    X, Y = np.meshgrid(xs, ys)
    for t in (0.0, 3.3, 7.99, 8.0, 12.5, 1e9, np.nan):
        gu, gv = flow.velocity_on_grid(xs, ys, t)
        pu, pv = flow.velocity(X, Y, t)
        assert gu.shape == X.shape
        assert np.array_equal(gu, pu, equal_nan=True) and np.array_equal(gv, pv, equal_nan=True), t
    assert np.isnan(gu).all()                                   # a NaN time
    # the helper falls back on velocity() for a flow without its own grid sampler
    sx, sy = np.linspace(1.0, 39.0, 5), np.linspace(2.0, 30.0, 4)
    su, sv = velocity_on_grid(Swirl(), sx, sy, 25.0)
    ref = Swirl().velocity(*np.meshgrid(sx, sy), 25.0)
    assert su.shape == (4, 5) and np.isfinite(su).sum() == 19          # one node on the dry island
    assert np.array_equal(su, ref[0], equal_nan=True) and np.array_equal(sv, ref[1], equal_nan=True)
    assert np.array_equal(velocity_on_grid(flow, xs, ys, 3.3)[0], flow.velocity(X, Y, 3.3)[0], equal_nan=True)


def test_make_flow_rejects_unknown_names():
    with pytest.raises(FlowError, match="unknown flow"):
        make_flow("triple_cylinder")


# ---- the plot command -----------------------------------------------------------------------------
def _is_png(path: Path) -> bool:
    return path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_plot_command_renders_gyres_and_a_small_cylinder_wake(tmp_path, cache, capsys):
    from khalasi_flow_sim.plot import main

    assert main(["double_gyre", "--out", str(tmp_path / "dg.png"), "--time", "60", "--resolution", "120"]) == 0
    assert main(["quad_gyre", "--out", str(tmp_path / "qg.png"), "--field", "vorticity",
                 "--resolution", "120"]) == 0
    params = [f"--param={k}={v}" for k, v in TINY.items()] + ["--param=progress=false"]
    assert main(["single_cylinder", "--out", str(tmp_path / "sc.png"), "--resolution", "96", *params]) == 0
    for name in ("dg", "qg", "sc"):
        assert _is_png(tmp_path / f"{name}.png")
    assert main(["no_such_flow", "--out", str(tmp_path / "x.png")]) == 2
    assert "unknown flow" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


@needs_ocean
def test_plot_command_renders_an_ocean_sample(tmp_path):
    from khalasi_flow_sim.plot import main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main([str(OCEAN / "noaa_rtofs_washington_2024-10.nc"), "--out", str(tmp_path / "r.png"),
                   "--param", "rescale_to=[300, 0.8]", "--param", "refine=2", "--resolution", "120"])
    assert rc == 0 and _is_png(tmp_path / "r.png")
