"""Reading real ocean-current products: the pieces behind :func:`khalasi_flow_sim.netcdf.load_netcdf_flow`.

One concern per module:

* :mod:`.sources`  -- a path, folder, glob, list of files or Zarr store opened as one lazy dataset, combined on time;
* :mod:`.discover` -- which variables are the velocity, time, depth and horizontal axes (cf-xarray first, then a
  documented fallback of product names);
* :mod:`.units`    -- speed and length units converted by pint (cf-xarray's CF unit registry);
* :mod:`.timeaxis` -- CF time decoding, NaT recovery, refusal of non-monotonic or duplicated times;
* :mod:`.frame`    -- the local ENU frame (equirectangular by default, a pyproj azimuthal-equidistant one on request);
* :mod:`.regrid`   -- uniform axes and the Delaunay resampling of projected / curvilinear grids;
* :mod:`.chart`    -- the static land mask (the chart) and the filling of data gaps inside the water.
"""
import warnings


class FlowWarning(UserWarning):
    """A flow was loaded, but with an assumption the user should know about."""


def warn(msg: str) -> None:
    warnings.warn(msg, FlowWarning, stacklevel=3)


def attr(var, key) -> str:
    return str(var.attrs.get(key, "") or "").strip()
