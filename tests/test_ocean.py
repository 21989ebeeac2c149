"""Real ocean data as users have it: multi-file products, Zarr, CF discovery, bad time axes, land versus gaps.

Every dataset here is small and written by the test itself; the shipped
samples (``../shared/data/ocean``) are used only where their own behaviour is
the point (the chart invariant, the aeqd frame).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from khalasi_flow_sim import FlowError, chart_raster, is_water, make_flow
from khalasi_flow_sim.netcdf import FlowWarning, load_netcdf_flow
from ocean_data import OCEAN, needs_ocean

LAT = np.linspace(40.0, 40.45, 10)
LON = np.linspace(-70.0, -69.4, 13)


def field(hours):
    """u = 0.1 + 0.01 h + 0.02 (lat - 40), v = -0.05: linear in time and space, so every fill is checkable."""
    h = np.asarray(hours, dtype=float)[:, None, None]
    u = 0.1 + 0.01 * h + 0.02 * (LAT[None, :, None] - 40.0) + 0.0 * LON[None, None, :]
    return u.astype(np.float32), np.full_like(u, -0.05, dtype=np.float32)


def dataset(hours, units="hours since 2020-01-01 00:00:00", names=("uo", "vo"), std=True, land=True, time=None):
    import xarray as xr

    u, v = field(hours)
    if land:                                            # a 3 x 3 island
        u[:, 4:7, 5:8] = np.nan
        v[:, 4:7, 5:8] = np.nan
    au = {"standard_name": "eastward_sea_water_velocity", "units": "m s-1"} if std else {"units": "m s-1"}
    av = {"standard_name": "northward_sea_water_velocity", "units": "m s-1"} if std else {"units": "m s-1"}
    t = np.asarray(hours, dtype=float) if time is None else np.asarray(time, dtype=float)
    return xr.Dataset({names[0]: (("time", "lat", "lon"), u, au), names[1]: (("time", "lat", "lon"), v, av)},
                      coords={"time": ("time", t, {"units": units, "standard_name": "time"}),
                              "lat": ("lat", LAT, {"units": "degrees_north", "standard_name": "latitude"}),
                              "lon": ("lon", LON, {"units": "degrees_east", "standard_name": "longitude"})})


def daily_files(tmp_path, days=3, skip=()):
    """One file per day, each with its own reference date (as archives write them): 6 steps of 4 h."""
    folder = tmp_path / "daily"
    folder.mkdir()
    paths = []
    for d in range(days):
        if d in skip:
            continue
        hours = 24 * d + 4 * np.arange(6)
        ds = dataset(hours, units=f"hours since 2020-01-{1 + d:02d} 00:00:00", time=4 * np.arange(6))
        p = folder / f"cur_2020010{1 + d}.nc"
        ds.to_netcdf(p)
        paths.append(p)
    return folder, paths


def quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


def sea_points(flow, n=200, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, flow.bounds[1], n)
    y = rng.uniform(0, flow.bounds[3], n)
    return x, y


# ---- datasets, not files -------------------------------------------------------------------------
def test_daily_files_as_folder_glob_and_list_load_as_one_record(tmp_path):
    folder, paths = daily_files(tmp_path)
    single = tmp_path / "all.nc"
    dataset(4 * np.arange(18)).to_netcdf(single)
    ref = make_flow(str(single))
    for source in (str(folder), str(folder / "cur_*.nc"), [str(p) for p in reversed(paths)]):
        flow = make_flow(source)
        assert flow.u.shape == ref.u.shape == (18, 10, 13)
        assert flow.dt_record == 4 * 3600.0 and len(flow.params["files"]) == 3
        np.testing.assert_array_equal(flow.u, ref.u)
        np.testing.assert_array_equal(flow.water_cells, ref.water_cells)
        assert flow.params["time_origin"] == "2020-01-01T00:00:00"


def test_a_missing_day_is_a_warned_gap_and_overlapping_files_are_refused(tmp_path):
    folder, _ = daily_files(tmp_path, days=3, skip=(1,))
    with pytest.warns(FlowWarning, match=r"time gap of 28 h between .*cur_20200101.nc and .*cur_20200103.nc"):
        flow = make_flow(str(folder))
    assert flow.dt_record == 4 * 3600.0 and flow.u.shape[0] == 18      # resampled across the missing day
    x, y = flow.latlon_to_xy(np.array([40.0]), np.array([-70.0]))
    u, _ = flow.velocity(x, y, 30 * 3600.0)                             # inside the gap: linear in time
    assert u[0] == pytest.approx(0.1 + 0.01 * 30, abs=1e-5)
    dataset(16 + 4 * np.arange(6), units="hours since 2020-01-01 00:00:00").to_netcdf(folder / "cur_overlap.nc")
    with pytest.raises(FlowError, match=r"time (repeats|goes back) .*files .*cur_2020010\d.nc and .*cur_overlap.nc"):
        quiet(make_flow, str(folder))


def test_files_that_store_both_ends_share_a_boundary_frame_which_is_dropped_once(tmp_path):
    folder = tmp_path / "ofs"
    folder.mkdir()
    for d in range(2):                             # 0..24 h and 24..48 h, the 24 h frame in both
        hours = 24 * d + 4 * np.arange(7)
        dataset(hours, units="hours since 2020-01-01").to_netcdf(folder / f"ofs_{d}.nc")
    with pytest.warns(FlowWarning, match="repeats the last of .*ofs_0.nc with the same data; dropped"):
        flow = make_flow(str(folder))
    assert flow.u.shape[0] == 13 and flow.dt_record == 4 * 3600.0


@pytest.mark.filterwarnings("ignore:Consolidated metadata")
def test_zarr_store_loads_like_the_netcdf_file(tmp_path):
    ds = dataset(4 * np.arange(6))
    ds.to_netcdf(tmp_path / "a.nc")
    ds.to_zarr(tmp_path / "a.zarr")
    a, z = make_flow(str(tmp_path / "a.nc")), make_flow(str(tmp_path / "a.zarr"))
    np.testing.assert_array_equal(a.u, z.u)
    assert a.bounds == z.bounds and a.dt_record == z.dt_record


def test_sources_that_are_not_there_name_the_problem(tmp_path):
    with pytest.raises(FlowError, match="no files match"):
        make_flow(str(tmp_path / "nothing_*.nc"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(FlowError, match="folder has no NetCDF files"):
        make_flow(str(tmp_path / "empty"))
    with pytest.raises(FlowError, match="file not found"):
        make_flow([str(tmp_path / "absent.nc")])


def test_bbox_and_time_window_cut_the_record(tmp_path):
    p = tmp_path / "a.nc"
    dataset(np.arange(12.0)).to_netcdf(p)
    flow = make_flow(str(p), bbox=(-69.925, 40.075, -69.575, 40.325), time=("2020-01-01T03:00", "2020-01-01T07:00"))
    assert flow.u.shape == (5, 5, 7)                                    # lat 40.1..40.3, lon -69.9..-69.6
    assert flow.params["time_origin"] == "2020-01-01T03:00:00"
    assert flow.params["origin_lat"] == pytest.approx(40.1 - 0.025, abs=1e-6)
    x, y = flow.latlon_to_xy(np.array([40.15]), np.array([-69.85]))
    assert flow.velocity(x, y, 0.0)[0][0] == pytest.approx(0.1 + 0.03 + 0.02 * 0.15, abs=1e-6)
    with pytest.raises(FlowError, match="no grid cells inside bbox"):
        make_flow(str(p), bbox=(10, 10, 11, 11))
    with pytest.raises(FlowError, match="no time steps in the window"):
        make_flow(str(p), time=("2021-01-01", None))


# ---- discovery by library --------------------------------------------------------------------------
def test_product_names_are_found_by_their_cf_standard_names(tmp_path):
    ds = dataset(np.arange(3.0), names=("eastward_eulerian_current_velocity", "northward_eulerian_current_velocity"))
    ds.to_netcdf(tmp_path / "a.nc")
    flow = make_flow(str(tmp_path / "a.nc"))
    assert flow.params["u_var"] == "eastward_eulerian_current_velocity"
    assert flow.params["found_by"] == "standard_name 'eastward_sea_water_velocity'"
    # a standard name outside the usual list, found by its eastward/northward pattern
    ds = dataset(np.arange(3.0), names=("ugos", "vgos"))
    ds["ugos"].attrs["standard_name"] = "surface_geostrophic_eastward_sea_water_velocity"
    ds["vgos"].attrs["standard_name"] = "surface_geostrophic_northward_sea_water_velocity"
    ds.to_netcdf(tmp_path / "b.nc")
    assert make_flow(str(tmp_path / "b.nc")).params["found_by"].startswith("standard_name 'surface_geostrophic")
    # no standard names: the documented fallback reads the names
    ds = dataset(np.arange(3.0), names=("eastward_eulerian_current_velocity", "northward_eulerian_current_velocity"),
                 std=False)
    ds.to_netcdf(tmp_path / "c.nc")
    assert make_flow(str(tmp_path / "c.nc")).params["found_by"] == "long_name/name"


def test_an_uninterpretable_file_names_what_was_needed_and_the_candidates_seen(tmp_path):
    ds = dataset(np.arange(3.0), names=("speed_a", "speed_b"), std=False)
    ds.to_netcdf(tmp_path / "a.nc")
    with pytest.raises(FlowError) as e:
        make_flow(str(tmp_path / "a.nc"))
    msg = str(e.value)
    assert "no surface velocity variables found" in msg and "needed an eastward/northward pair" in msg
    assert "candidates seen" in msg and "speed_a('time', 'lat', 'lon')" in msg and "units='m s-1'" in msg


def test_units_are_converted_by_pint(tmp_path):
    ds = dataset(np.arange(3.0))
    ds["uo"] = ds.uo * 100
    ds["uo"].attrs.update(units="centimeter second-1", standard_name="eastward_sea_water_velocity")
    ds["vo"] = ds.vo / 0.514444
    ds["vo"].attrs.update(units="knots", standard_name="northward_sea_water_velocity")
    ds.to_netcdf(tmp_path / "a.nc")
    flow = make_flow(str(tmp_path / "a.nc"))
    assert flow.params["velocity_units_factor"] == [0.01, pytest.approx(1852 / 3600, rel=1e-12)]
    assert np.nanmin(flow.v) == pytest.approx(-0.05 * 0.514444 / (1852 / 3600) / 0.514444 * 0.514444, rel=1e-5)


def test_a_projected_grid_with_only_a_grid_mapping_gets_latlon_from_pyproj(tmp_path):
    """Polar stereographic x/y with a CF grid_mapping and no 2D lat/lon: an east current stays east."""
    import xarray as xr
    from pyproj import CRS, Transformer

    gm = {"grid_mapping_name": "polar_stereographic", "straight_vertical_longitude_from_pole": 58.0,
          "latitude_of_projection_origin": 90.0, "scale_factor_at_projection_origin": 0.933,
          "false_easting": 0.0, "false_northing": 0.0, "earth_radius": 6371000.0}
    X = np.arange(-2.9e6, -2.5e6 + 1, 20000.0)
    Y = np.arange(-2.0e6, -1.7e6 + 1, 20000.0)
    tr = Transformer.from_crs(CRS.from_cf(gm), CRS.from_cf(gm).geodetic_crs, always_xy=True)
    lon, lat = tr.transform(*np.meshgrid(X, Y))
    lam = np.radians(lon - 58.0)                     # east is lam counter-clockwise from the grid's +x
    ug = np.repeat((0.5 * np.cos(lam))[None], 2, 0).astype(np.float32)
    vg = np.repeat((0.5 * np.sin(lam))[None], 2, 0).astype(np.float32)
    ds = xr.Dataset({"u": (("time", "y", "x"), ug, {"standard_name": "sea_water_x_velocity", "units": "m/s",
                                                    "grid_mapping": "crs"}),
                     "v": (("time", "y", "x"), vg, {"standard_name": "sea_water_y_velocity", "units": "m/s",
                                                    "grid_mapping": "crs"}),
                     "crs": ((), 0, gm)},
                    coords={"time": ("time", [0.0, 1.0], {"units": "hours since 2020-01-01"}),
                            "x": ("x", X, {"units": "m", "standard_name": "projection_x_coordinate"}),
                            "y": ("y", Y, {"units": "m", "standard_name": "projection_y_coordinate"})})
    ds.to_netcdf(tmp_path / "ps.nc")
    flow = make_flow(str(tmp_path / "ps.nc"))
    assert flow.params["grid"] == "projected+latlon" and flow.params["grid_relative_rotated"]
    xx, yy = np.meshgrid(np.linspace(0, flow.bounds[1], 40), np.linspace(0, flow.bounds[3], 40))
    u, v = flow.velocity(xx, yy, 0.0)
    ok = np.isfinite(u)
    assert ok.mean() > 0.3
    np.testing.assert_allclose(u[ok], 0.5, atol=3e-3)
    np.testing.assert_allclose(v[ok], 0.0, atol=3e-3)


@pytest.mark.parametrize("levels, positive, surface", [([0.5, 10.0, 50.0], "down", 0),
                                                       ([-50.0, -10.0, -0.5], "up", 2)])
def test_several_depth_levels_take_the_one_nearest_the_surface(tmp_path, levels, positive, surface):
    import xarray as xr

    base = dataset(np.arange(3.0), land=False)
    scale = np.array([3.0, 2.0, 1.0]) if surface == 2 else np.array([1.0, 2.0, 3.0])
    ds = xr.Dataset({n: (("time", "depth", "lat", "lon"), base[n].values[:, None] * scale[None, :, None, None],
                         base[n].attrs) for n in ("uo", "vo")},
                    coords={**{k: base[k] for k in ("time", "lat", "lon")},
                            "depth": ("depth", levels, {"positive": positive, "units": "m", "axis": "Z"})})
    ds.to_netcdf(tmp_path / "a.nc")
    with pytest.warns(FlowWarning, match=f"has 3 levels; using the one nearest the surface \\(index {surface}\\)"):
        flow = make_flow(str(tmp_path / "a.nc"))
    assert np.nanmin(flow.v) == pytest.approx(-0.05, abs=1e-7)        # the surface level's own values


# ---- robust time -----------------------------------------------------------------------------------
def test_a_nat_time_is_recovered_from_the_regular_axis_with_a_warning(tmp_path):
    ds = dataset(np.arange(6.0))
    t = ds.time.values.copy()
    t[2] = -999.0
    ds = ds.assign_coords(time=("time", t, {"units": "hours since 2020-01-01", "_FillValue": -999.0}))
    ds.to_netcdf(tmp_path / "a.nc")
    with pytest.warns(FlowWarning, match=r"frames \[2\] have no time .*recovered from the regular 3600 s spacing"):
        flow = make_flow(str(tmp_path / "a.nc"))
    assert flow.u.shape[0] == 6 and flow.dt_record == 3600.0
    x, y = flow.latlon_to_xy(np.array([40.0]), np.array([-70.0]))
    assert flow.velocity(x, y, 2 * 3600.0)[0][0] == pytest.approx(0.12, abs=1e-6)   # frame 2 kept, in place


def test_a_nat_time_on_an_irregular_axis_drops_its_frame_with_a_warning(tmp_path):
    ds = dataset(np.array([0.0, 1.0, 2.0, 4.0, 5.0]), time=[0.0, 1.0, -999.0, 4.0, 5.0])
    ds["time"].attrs["_FillValue"] = -999.0
    ds.to_netcdf(tmp_path / "a.nc")
    with pytest.warns(FlowWarning, match=r"frames \[2\] have no time .*not regular; those frames are dropped"):
        flow = make_flow(str(tmp_path / "a.nc"))
    assert flow.params["n_source_frames"] == 4


@pytest.mark.parametrize("times, problem", [([0.0, 1.0, 3.0, 2.0], "goes back at frames 2 -> 3"),
                                            ([0.0, 1.0, 1.0, 2.0], "repeats at frames 1 -> 2"),
                                            ([20.0, 21.0, 22.0, 23.0, 0.0, 1.0], "goes back at frames 3 -> 4")])
def test_non_monotonic_or_repeated_times_are_refused(tmp_path, times, problem):
    dataset(np.arange(len(times), dtype=float), time=times).to_netcdf(tmp_path / "a.nc")
    with pytest.raises(FlowError, match=f"variable 'time': time {problem}"):
        make_flow(str(tmp_path / "a.nc"))


def test_a_single_time_step_is_a_steady_flow_with_a_warning(tmp_path):
    dataset([5.0]).to_netcdf(tmp_path / "a.nc")
    with pytest.warns(FlowWarning, match="a single time step .*steady"):
        flow = make_flow(str(tmp_path / "a.nc"), land="record")
    x, y = flow.latlon_to_xy(np.array([40.0]), np.array([-70.0]))
    assert flow.velocity(x, y, 0.0)[0][0] == flow.velocity(x, y, 1e6)[0][0] == pytest.approx(0.15, abs=1e-6)


# ---- land versus gaps ------------------------------------------------------------------------------
def test_inf_and_1e30_velocities_are_warned_and_treated_as_missing(tmp_path):
    ds = dataset(np.arange(6.0))
    u = ds.uo.values.copy()
    u[2, 1, 1] = np.inf            # one frame: a gap, filled
    u[:, 8, 10] = 1e30             # every frame: never valid, land
    ds["uo"] = (ds.uo.dims, u, ds.uo.attrs)
    ds.to_netcdf(tmp_path / "a.nc")
    with pytest.warns(FlowWarning, match="7 values are infinite or above 100 m/s"):
        flow = make_flow(str(tmp_path / "a.nc"))
    assert not flow.water_cells[8, 10] and flow.water_cells[1, 1]
    assert np.isfinite(flow.u[2, 1, 1]) and flow.params["gaps_filled"]["space"] == 1
    assert np.all(np.abs(flow.u[np.isfinite(flow.u)]) < 1)


def test_hourly_coverage_holes_are_gaps_filled_and_counted_not_land(tmp_path):
    """A radar-like record: coverage holes move every hour; the island is never covered."""
    ds = dataset(np.arange(10.0))
    u, v = ds.uo.values.copy(), ds.vo.values.copy()
    rng = np.random.default_rng(3)
    holes = np.zeros(u.shape, dtype=bool)
    for k in range(1, 9):                          # (frames 0 and 9 complete: every hole has data either side)
        j, i = rng.integers(0, 8), rng.integers(0, 9)
        holes[k, j:j + 2, i:i + 4] = True          # a 2 x 4 hole, somewhere new each hour
    holes[4:6, 0, 0] = True
    holes[:, 4:7, 5:8] = False                     # the island stays land
    u[holes] = np.nan
    v[holes] = np.nan
    u[:, :, 12] = np.nan                           # the outer column: covered only in frame 7
    v[:, :, 12] = np.nan
    u[7, :, 12], v[7, :, 12] = field([7.0])[0][0, :, 12], -0.05
    ds["uo"] = (ds.uo.dims, u, ds.uo.attrs)
    ds["vo"] = (ds.vo.dims, v, ds.vo.attrs)
    ds.to_netcdf(tmp_path / "radar.nc")
    flow = make_flow(str(tmp_path / "radar.nc"), gap_cells=0)          # time interpolation only, checkable
    n_water = 10 * 13 - 9
    expected = (holes.sum() + 9 * 10) / (n_water * 10)
    assert flow.params["gap_fraction"] == pytest.approx(expected)
    assert flow.params["land_source"] == "never wet over the record"
    assert flow.water_cells.sum() == n_water and not flow.water_cells[4:7, 5:8].any()
    ref, _ = field(np.arange(10.0))
    interior = np.zeros((10, 13), bool)
    interior[:, :12] = True
    interior[4:7, 5:8] = False
    filled = holes & interior[None] & np.isfinite(flow.u)
    assert filled.sum() > 0.8 * (holes & interior[None]).sum()
    np.testing.assert_allclose(flow.u[filled], ref[filled], atol=1e-6)           # linear in time: exact
    st = flow.params["gaps_filled"]
    assert st["space"] == 0 and st["time"] > 0 and st["time"] + st["far"] == holes.sum() + 90
    # velocity: finite in the filled holes (water), NaN on the island (land)
    xi, yi = flow.latlon_to_xy(np.array([LAT[5]]), np.array([LON[6]]))
    assert np.isnan(flow.velocity(xi, yi, 0.0)[0]).all() and not flow.water(xi, yi).any()


def test_a_mask_variable_is_the_chart_and_zeros_on_land_are_not_water(tmp_path):
    ds = dataset(np.arange(4.0), land=False)
    u, v = ds.uo.values.copy(), ds.vo.values.copy()
    sea = np.ones((10, 13), dtype=np.int8)
    sea[:3, :4] = 0                                # land by the mask, written as 0 m/s (NEMO style)
    u[:, :3, :4] = 0.0
    v[:, :3, :4] = 0.0
    u[1, 7, 7] = np.nan                            # a gap in the water
    v[1, 7, 7] = np.nan
    ds["uo"] = (ds.uo.dims, u, ds.uo.attrs)
    ds["vo"] = (ds.vo.dims, v, ds.vo.attrs)
    ds["mask"] = (("lat", "lon"), sea, {"standard_name": "sea_binary_mask"})
    ds.to_netcdf(tmp_path / "nemo.nc")
    flow = make_flow(str(tmp_path / "nemo.nc"))
    assert flow.params["land_source"] == "variable 'mask'"
    np.testing.assert_array_equal(flow.water_cells, sea.astype(bool))
    assert np.isnan(flow.u[:, :3, :4]).all()
    assert flow.params["gap_fraction"] == pytest.approx(1 / (4 * sea.sum()))
    assert flow.u[1, 7, 7] == pytest.approx(field([1.0])[0][0, 7, 7], abs=1e-6)   # nearest neighbour, same row
    with pytest.raises(FlowError, match="land='variable' but no land/sea mask"):
        make_flow(str(_write_without_mask(ds, tmp_path)), land="variable")


def _write_without_mask(ds, tmp_path):
    p = tmp_path / "nomask.nc"
    ds.drop_vars("mask").to_netcdf(p)
    return p


def test_a_single_frame_latlon_snapshot_takes_land_from_the_global_land_mask(tmp_path):
    """Puget Sound approaches: land per global-land-mask, coverage holes over the sea are gaps."""
    import xarray as xr
    from global_land_mask import globe

    lat = np.linspace(47.0, 48.5, 16)
    lon = np.linspace(-125.0, -122.5, 21)
    u = np.full((1, 16, 21), 0.2, dtype=np.float32)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    ocean = globe.is_ocean(LA, LO)
    u[0, ~ocean] = np.nan
    u[0, 3:5, 2:4] = np.nan                         # a coverage hole off the coast
    ds = xr.Dataset({"u": (("time", "lat", "lon"), u, {"standard_name": "surface_eastward_sea_water_velocity",
                                                       "units": "m/s"}),
                     "v": (("time", "lat", "lon"), u * 0, {"standard_name": "surface_northward_sea_water_velocity",
                                                           "units": "m/s"})},
                    coords={"time": ("time", [0.0], {"units": "hours since 2024-01-01"}),
                            "lat": ("lat", lat, {"units": "degrees_north"}),
                            "lon": ("lon", lon, {"units": "degrees_east"})})
    ds.to_netcdf(tmp_path / "snap.nc")
    flow = quiet(make_flow, str(tmp_path / "snap.nc"))
    assert flow.params["land_source"] == "global-land-mask"
    assert 0.2 < flow.params["water_fraction"] < 0.9
    assert flow.water_cells[3:5, 2:4].all()                                 # the hole is water, filled
    assert np.allclose(flow.u[0, 3:5, 2:4], 0.2)
    assert flow.params["gap_fraction"] > 0


# ---- the chart is the flow's water -----------------------------------------------------------------
def test_water_is_exactly_where_velocity_is_finite(tmp_path):
    dataset(np.arange(5.0)).to_netcdf(tmp_path / "a.nc")
    flows = [make_flow(str(tmp_path / "a.nc"), refine=2)]
    if OCEAN is not None:
        flows += [quiet(make_flow, str(OCEAN / n)) for n in ("noaa_rtofs_washington_2024-10.nc",
                                                             "met_arctic20km_2017-02.nc")]
    for flow in flows:
        x, y = sea_points(flow, 3000)
        wet = flow.water(x, y)
        assert 0.1 < wet.mean() < 0.99
        for t in (0.0, 0.37 * flow.duration, flow.duration):
            u, v = flow.velocity(x, y, t)
            np.testing.assert_array_equal(np.isfinite(u) & np.isfinite(v), wet)
        assert not is_water(flow, np.array([-1.0]), np.array([1.0]))[0]      # outside the bounds
        raster, origin = chart_raster(flow, flow.dx / 2)
        assert origin == (0.0, 0.0) and raster.any() and not raster.all()


@needs_ocean
def test_the_aeqd_frame_is_true_to_distance_and_close_to_the_equirectangular_default():
    from pyproj import Geod

    path = str(OCEAN / "noaa_rtofs_washington_2024-10.nc")
    eq = quiet(make_flow, path)
    aeqd = quiet(make_flow, path, frame="aeqd")
    assert aeqd.params["frame"] == "aeqd" and aeqd.params["max_scale_error"] < 2e-3
    geod = Geod(ellps="WGS84")
    lat = np.array([46.7, 47.5, 48.8, 49.6])
    lon = np.array([-126.7, -125.0, -126.0, -124.1])
    x, y = aeqd.latlon_to_xy(lat, lon)
    cx, cy = aeqd.latlon_to_xy(aeqd.params["centre_lat"], aeqd.params["centre_lon"])
    _, _, d = geod.inv(np.full(4, aeqd.params["centre_lon"]), np.full(4, aeqd.params["centre_lat"]), lon, lat)
    np.testing.assert_allclose(np.hypot(x - cx, y - cy), d, rtol=1e-9)
    la, lo = aeqd.xy_to_latlon(x, y)
    np.testing.assert_allclose(la, lat, atol=1e-9)
    np.testing.assert_allclose(lo, lon, atol=1e-9)
    # the same sea point, through either frame: the same current within the resampling error
    xe, ye = eq.latlon_to_xy(lat[:2], lon[:2])
    ue, ve = eq.velocity(xe, ye, 3600.0 * 24)
    ua, va = aeqd.velocity(x[:2], y[:2], 3600.0 * 24)
    ok = np.isfinite(ue) & np.isfinite(ua)
    assert ok.any()
    assert np.max(np.hypot(ue - ua, ve - va)[ok]) < 0.1


def test_bad_loader_arguments_are_one_line_errors(tmp_path):
    dataset(np.arange(3.0)).to_netcdf(tmp_path / "a.nc")
    for kw, match in (({"frame": "utm"}, "frame must be one of"), ({"land": "sea"}, "land must be one of"),
                      ({"gap_frames": 0}, "gap_frames must be a positive integer"),
                      ({"bbox": (1, 2)}, "bbox must be"), ({"time": "2020"}, "time must be")):
        with pytest.raises(FlowError, match=match):
            load_netcdf_flow(str(tmp_path / "a.nc"), **kw)


# ---- inspect ---------------------------------------------------------------------------------------
def test_inspect_reports_what_the_loader_found_and_draws_a_quick_look(tmp_path, capsys):
    from khalasi_flow_sim.inspect import main

    folder, _ = daily_files(tmp_path)
    out = tmp_path / "look.png"
    assert main([str(folder / "cur_*.nc"), "--out", str(out), "--time", "3600"]) == 0
    text = capsys.readouterr().out
    for needle in ("3 files (cur_20200101.nc ... cur_20200103.nc)",
                   "u = 'uo', v = 'vo'  (found by standard_name 'eastward_sea_water_velocity'",
                   "latlon in the equirectangular frame: 13 x 10 cells", "18 frames, step 4 h, span 68 h",
                   "water 93.1 %", "from never wet over the record", "gaps         0.00 %", "peak speed   0.791"):
        assert needle in text, (needle, text)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main([str(tmp_path / "absent.nc")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert main([str(folder), "--param", "frame"]) == 2
    assert "--param expects KEY=VALUE" in capsys.readouterr().err
    assert main([str(folder), "--param", "frame=utm"]) == 2
    assert "frame must be one of" in capsys.readouterr().err
