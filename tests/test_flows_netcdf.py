"""Tests of khalasi_flow_sim's NetCDF loader on the shared ocean samples and on small synthetic files.

(Real-data cases as users have them, multi-file, Zarr, CF discovery, bad time axes: ``test_ocean.py``.)
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from khalasi_flow_sim import FlowError, make_flow
from ocean_data import OCEAN, needs_ocean


# ---- NetCDF: the shared ocean samples -------------------------------------------------------------
def erode(mask: np.ndarray, r: int) -> np.ndarray:
    """Cells of ``mask`` whose whole (2r+1)^2 neighbourhood is in ``mask`` (edges excluded)."""
    out = mask.copy()
    for dj in range(-r, r + 1):
        for di in range(-r, r + 1):
            out &= np.roll(np.roll(mask, dj, 0), di, 1)
    out[:r, :] = out[-r:, :] = False
    out[:, :r] = out[:, -r:] = False
    return out


@needs_ocean
def test_rtofs_sample_loads_with_water_finite_and_land_nan():
    import xarray as xr

    from khalasi_flow_sim.netcdf import FlowWarning

    path = OCEAN / "noaa_rtofs_washington_2024-10.nc"
    with pytest.warns(FlowWarning, match="no units attribute"):
        flow = make_flow(str(path))
    assert flow.bounds[:1] == (0.0,) and flow.bounds[2] == 0.0
    assert flow.params["u_var"] == "water_u" and flow.params["grid"] == "latlon"
    assert flow.dt_record == 3 * 3600.0 and flow.u.shape == (64, 38, 34)
    with xr.open_dataset(path, decode_times=False) as ds:
        raw_u = ds.water_u.values
        raw_v = ds.water_v.values
        lat, lon = np.meshgrid(ds.lat.values.astype(float), ds.lon.values.astype(float), indexing="ij")
    x, y = flow.latlon_to_xy(lat, lon)
    # the file's cell centres land on the flow's cell centres (float32 coordinate jitter aside)
    xc = (np.arange(34) + 0.5) * flow.dx
    yc = (np.arange(38) + 0.5) * flow.dy
    assert np.max(np.abs(x - xc[None, :])) < 1e-3 * flow.dx
    assert np.max(np.abs(y - yc[:, None])) < 1e-3 * flow.dy
    x, y = np.meshgrid(xc, yc)
    for k in (0, 31, 63):
        u, v = flow.velocity(x, y, k * flow.dt_record)
        water = np.isfinite(raw_u[k])
        assert 0.2 < (~water).mean() < 0.5              # the README's 35 % land
        assert np.isnan(u[~water]).all() and np.isnan(v[~water]).all()
        # bilinear sampling is NaN wherever a stencil corner is land (the coast is conservative),
        # so exact values are checked on water cells away from it; that is most of the water
        sea = erode(water, 1)
        assert sea.sum() > 0.7 * water.sum()
        np.testing.assert_allclose(u[sea], raw_u[k][sea], atol=1e-6)
        np.testing.assert_allclose(v[sea], raw_v[k][sea], atol=1e-6)
        assert np.isfinite(u[water]).mean() > 0.7
    x, y = flow.latlon_to_xy(lat, lon)
    lat2, lon2 = flow.xy_to_latlon(x, y)
    np.testing.assert_allclose(lat2, lat, atol=1e-9)
    np.testing.assert_allclose(lon2, lon, atol=1e-9)


@needs_ocean
def test_met_sample_rotates_grid_relative_vectors_and_keeps_land_nan():
    """MET: polar stereographic (lon0 = 58 E), u/v along the grid's x/y.

    On a north-polar stereographic grid the grid x axis points (lon0 - lon)
    counter-clockwise from east; the loader computes it from the lat/lon fields
    instead, and must agree.  East/north velocities from that independent
    rotation, sampled at the source cell centres (after resampling onto the
    regular local grid), must match the loader's.
    """
    import xarray as xr

    path = OCEAN / "met_arctic20km_2017-02.nc"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        flow = make_flow(str(path))
    assert flow.params["grid_relative_rotated"] and flow.params["u_var"] == "u"
    with xr.open_dataset(path, decode_times=False) as ds:
        lon0 = float(ds.polar_stereographic.attrs["straight_vertical_longitude_from_pole"])
        lat, lon = ds.latitude.values, ds.longitude.values
        ug, vg = ds.u.values[:, 0], ds.v.values[:, 0]
    lo, hi = flow.params["grid_rotation_deg"]
    assert lo == pytest.approx(lon0 - lon.max(), abs=0.5) and hi == pytest.approx(lon0 - lon.min(), abs=0.5)
    a = np.radians(lon0 - lon)
    ue = ug * np.cos(a) - vg * np.sin(a)
    vn = ug * np.sin(a) + vg * np.cos(a)
    x, y = flow.latlon_to_xy(lat, lon)
    water = np.isfinite(ug[0])
    # resampled onto a grid rotated ~54 degrees from the source, then sampled bilinearly: the
    # coast may move by up to ~2 source cells; check water and land away from it
    interior = erode(water, 2)
    dry = erode(~water, 1)
    assert interior.sum() > 400 and dry.sum() > 100
    for k in (0, 60, 120):
        u, v = flow.velocity(x, y, k * flow.dt_record)
        assert np.isfinite(u[interior]).all() and np.isfinite(v[interior]).all()
        assert np.isnan(u[dry]).all()
        err = np.hypot(u[interior] - ue[k][interior], v[interior] - vn[k][interior])
        ref = np.hypot(ue[k][interior], vn[k][interior])
        assert np.median(err) < 0.1 * np.median(ref)     # measured ~0.035; ~0.93 without the rotation
        assert np.corrcoef(u[interior], ue[k][interior])[0, 1] > 0.98
        assert np.corrcoef(v[interior], vn[k][interior])[0, 1] > 0.98
        assert np.isfinite(u[water]).mean() > 0.7       # most of the water survives the resampling


@needs_ocean
@pytest.mark.slow
@pytest.mark.parametrize("name", ["noaa_rtofs_washington_2024-10.nc", "met_arctic20km_2017-02.nc"])
def test_ocean_samples_refine_and_rescale_to_the_training_scale(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        native = make_flow(str(OCEAN / name))
        flow = make_flow(str(OCEAN / name), refine=2, time_refine=2, rescale_to=(300.0, 0.8))
    n_t, n_y, n_x = native.u.shape
    assert flow.u.shape == (2 * n_t - 1, 2 * n_y, 2 * n_x)
    assert flow.bounds[1] == pytest.approx(300.0)
    aspect = native.bounds[3] / native.bounds[1]
    assert flow.bounds[3] == pytest.approx(300.0 * aspect)
    assert flow.peak_speed == pytest.approx(0.8, rel=1e-6)
    p = flow.params
    assert p["time_scale"] == pytest.approx(p["length_scale"] / p["speed_scale"])
    assert flow.dt_record == pytest.approx(native.dt_record / 2 * p["time_scale"])
    # drive an episode: 1500 control steps of 0.5 s from a seeded water start
    rng = np.random.default_rng(0)
    xx = rng.uniform(0, flow.bounds[1], 400)
    yy = rng.uniform(0, flow.bounds[3], 400)
    t0 = rng.uniform(0, max(flow.phase_period, 0.5))
    u, _ = flow.velocity(xx, yy, t0)
    assert 0.2 < np.isfinite(u).mean() < 0.9
    xs, ys = xx[np.isfinite(u)][:20], yy[np.isfinite(u)][:20]
    for step in range(1500):
        u, v = flow.velocity(xs, ys, t0 + 0.5 * step)
        assert np.isfinite(u).all()                     # staying put: the flow is defined in water all along
        assert np.all(np.hypot(u, v) <= 0.8 * (1 + 1e-6))


# ---- NetCDF: synthetic files ----------------------------------------------------------------------
def _write(ds, path):
    ds.to_netcdf(path)
    return path


def _latlon_ds(n_t=4, lat_desc=False, units="m/s", with_depth=True, time_units="hours since 2020-01-01"):
    import xarray as xr

    lat = np.linspace(40.0, 40.5, 6)
    lon = np.linspace(-70.0, -69.3, 8)
    if lat_desc:
        lat = lat[::-1]
    t = np.arange(n_t, dtype=float)
    LAT = np.broadcast_to(lat[:, None], (6, 8))
    u = np.empty((n_t, 1, 6, 8), dtype=np.float32)
    v = np.empty_like(u)
    for k in range(n_t):
        u[k, 0] = 0.1 * k + 0.01 * (LAT - 40.0)       # grows northwards and in time
        v[k, 0] = -0.2
    j = int(np.argmin(lat))                           # a land cell in the south-west corner
    u[:, :, j, 0] = np.nan
    v[:, :, j, 0] = np.nan
    dims = ("time", "depth", "lat", "lon")
    if not with_depth:
        u, v = u[:, 0], v[:, 0]
        dims = ("time", "lat", "lon")
    attrs_u = {"standard_name": "eastward_sea_water_velocity"}
    attrs_v = {"standard_name": "northward_sea_water_velocity"}
    if units is not None:
        attrs_u["units"] = attrs_v["units"] = units
    coords = {"time": ("time", t, {"units": time_units}), "lat": ("lat", lat, {"units": "degrees_north"}),
              "lon": ("lon", lon, {"units": "degrees_east"})}
    if with_depth:
        coords["depth"] = ("depth", [0.5], {"positive": "down"})
    return xr.Dataset({"uo": (dims, u, attrs_u), "vo": (dims, v, attrs_v)}, coords=coords)


@pytest.mark.parametrize("lat_desc", [False, True])
def test_synthetic_latlon_file_units_orientation_depth_and_land(tmp_path, lat_desc):
    path = _write(_latlon_ds(lat_desc=lat_desc, units="cm s-1"), tmp_path / "a.nc")
    flow = make_flow(str(path))
    assert flow.u.shape == (4, 6, 8) and flow.dt_record == 3600.0
    assert flow.params["u_var"] == "uo" and flow.params["velocity_units_factor"] == [0.01, 0.01]
    assert flow.params["origin_lat"] == pytest.approx(40.0 - 0.05, abs=1e-6)   # half a cell south of 40 N
    x, y = flow.latlon_to_xy(np.array([40.0, 40.5, 40.5]), np.array([-70.0, -70.0, -69.3]))
    u, v = flow.velocity(x, y, 3 * 3600.0)
    assert np.isnan(u[0]) and np.isnan(v[0])          # land stays land
    np.testing.assert_allclose(u[1:], 0.01 * (0.3 + 0.005), atol=1e-7)   # cm/s -> m/s, north larger
    np.testing.assert_allclose(v[1:], -0.002, atol=1e-7)
    assert y[1] > y[0]                                 # y is north whatever the storage order


def test_synthetic_file_without_units_warns_and_assumes_m_per_s(tmp_path):
    from khalasi_flow_sim.netcdf import FlowWarning

    path = _write(_latlon_ds(units=None, with_depth=False), tmp_path / "nounits.nc")
    with pytest.warns(FlowWarning, match="assuming m/s"):
        flow = make_flow(str(path))
    assert np.nanmin(flow.v) == pytest.approx(-0.2)


def test_irregular_time_steps_are_resampled_with_a_warning(tmp_path):
    from khalasi_flow_sim.netcdf import FlowWarning

    ds = _latlon_ds(n_t=4)
    ds = ds.assign_coords(time=("time", [0.0, 1.0, 3.0, 4.0], {"units": "hours since 2020-01-01"}))
    path = _write(ds, tmp_path / "irregular.nc")
    with pytest.warns(FlowWarning, match="irregular"):
        flow = make_flow(str(path))
    assert flow.dt_record == 3600.0 and flow.u.shape[0] == 5


@pytest.mark.parametrize("y_sign", [1.0, -1.0])
def test_projected_grid_relative_uniform_east_current_comes_out_east(tmp_path, y_sign):
    """A 0.5 m/s eastward current written as grid-relative u/v on a polar-stereographic grid.

    Spherical north-polar stereographic with central meridian lon0: east points
    (lon - lon0) counter-clockwise from the grid's +x, so grid-relative
    components are (0.5 cos(lon - lon0), 0.5 sin(lon - lon0)).  The loader must
    recover (0.5, 0) east/north everywhere in water, with the y axis stored in
    either direction.
    """
    import xarray as xr

    R, k0, lon0 = 6371000.0, 0.933, 58.0
    X = np.arange(-2.9e6, -2.5e6 + 1, 20000.0)
    Y = np.arange(-2.0e6, -1.7e6 + 1, 20000.0)[:: int(y_sign)]
    XX, YY = np.meshgrid(X, Y)
    rho = np.hypot(XX, YY)
    lat = 90.0 - 2 * np.degrees(np.arctan(rho / (2 * R * k0)))
    lam = np.degrees(np.arctan2(XX, -YY))
    lon = lon0 + lam
    ug = (0.5 * np.cos(np.radians(lam)))[None, None].repeat(3, 0).astype(np.float32)
    vg = (0.5 * np.sin(np.radians(lam)))[None, None].repeat(3, 0).astype(np.float32)
    ug[:, :, 5:8, 5:8] = np.nan
    vg[:, :, 5:8, 5:8] = np.nan
    ds = xr.Dataset(
        {"u": (("time", "depth", "Y", "X"), ug, {"standard_name": "x_sea_water_velocity", "units": "m/s"}),
         "v": (("time", "depth", "Y", "X"), vg, {"standard_name": "y_sea_water_velocity", "units": "m/s"}),
         "latitude": (("Y", "X"), lat, {"units": "degree_north", "standard_name": "latitude"}),
         "longitude": (("Y", "X"), (lon + 180) % 360 - 180, {"units": "degree_east", "standard_name": "longitude"})},
        coords={"time": ("time", [0.0, 3600.0, 7200.0], {"units": "seconds since 1970-01-01"}),
                "depth": ("depth", [0.0]), "X": ("X", X, {"units": "m"}), "Y": ("Y", Y, {"units": "m"})})
    path = _write(ds, tmp_path / "ps.nc")
    flow = make_flow(str(path))
    assert flow.params["grid"] == "projected+latlon" and flow.params["grid_relative_rotated"]
    xx, yy = np.meshgrid(np.linspace(0, flow.bounds[1], 60), np.linspace(0, flow.bounds[3], 60))
    u, v = flow.velocity(xx, yy, 1800.0)
    ok = np.isfinite(u)
    assert 0.3 < ok.mean() < 0.95                      # the rotated grid fills part of its ENU bounding box
    np.testing.assert_allclose(u[ok], 0.5, atol=2e-3)
    np.testing.assert_allclose(v[ok], 0.0, atol=2e-3)
    lat_land, lon_land = lat[6, 6], (lon[6, 6] + 180) % 360 - 180
    assert np.isnan(flow.velocity(*flow.latlon_to_xy(lat_land, lon_land), 0.0)[0])


# ---- bad files name the file, the variable and the problem ----------------------------------------
def _bad_files(tmp_path):
    import xarray as xr

    good = _latlon_ds()
    yield ("missing", good.drop_vars(["uo", "vo"]).assign(temp=good.uo * 0 + 1.0), "u/v",
           "no surface velocity variables")
    yield ("only_v", good.drop_vars(["uo"]), "u", "no matching eastward")
    yield ("no_time", good.isel(time=0, drop=True), "uo", "no time axis")
    t_bad = good.copy()
    t_bad["time"] = t_bad["time"].assign_attrs(units="fortnights")
    yield ("bad_time_units", t_bad, "time", "time units")
    allnan = good.copy()
    allnan["uo"] = allnan.uo * np.nan
    yield ("all_nan", allnan, "uo", "no finite values")
    units = good.copy()
    units["vo"] = units.vo.assign_attrs(units="degC")              # a unit, but not a speed
    yield ("bad_units", units, "vo", "unknown velocity units")
    nocoord = xr.Dataset({"uo": good.uo.drop_vars(["lat", "lon"]), "vo": good.vo.drop_vars(["lat", "lon"])})
    yield ("no_coords", nocoord, "uo", "no horizontal coordinates")


def test_bad_netcdf_files_raise_flow_errors_naming_file_variable_and_problem(tmp_path):
    n = 0
    for stem, ds, var, problem in _bad_files(tmp_path):
        path = _write(ds, tmp_path / f"{stem}.nc")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with pytest.raises(FlowError) as e:
                make_flow(str(path))
        msg = str(e.value)
        assert str(path) in msg and f"'{var}'" in msg and problem in msg, (stem, msg)
        n += 1
    assert n == 7
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"this is not a netcdf file" * 10)
    with pytest.raises(FlowError, match="cannot be read as NetCDF"):
        make_flow(str(junk))
    with pytest.raises(FlowError, match="file not found"):
        make_flow(str(tmp_path / "absent.nc"))
    with pytest.raises(FlowError, match="refine"):
        make_flow(str(_write(_latlon_ds(), tmp_path / "ok.nc")), refine=0)
