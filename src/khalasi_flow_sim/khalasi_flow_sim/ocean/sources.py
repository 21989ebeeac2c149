"""A dataset as users have it: one file, a folder of files, a glob, a list of files, or a Zarr store.

Every file is opened lazily (dask chunks when there are several, ``decode_times=False`` so the time
axis is decoded by :mod:`.timeaxis` per file, each with its own reference
date), the files are ordered by their first time and concatenated on the time
dimension by ``xarray.concat`` (grids must agree exactly: ``join="exact"``).
Nothing is read into memory until the loader has cut the region and time
window it needs.
"""
from __future__ import annotations

import glob as globmod
import os
from pathlib import Path

from ..field import FlowError

NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf", ".cdf", ".h5", ".hdf5")


def describe(source) -> str:
    """A short name of the source for messages."""
    if isinstance(source, (list, tuple)):
        return f"{len(source)} files ({Path(str(source[0])).name} ... {Path(str(source[-1])).name})" if len(
            source) > 1 else str(source[0]) if source else "[]"
    return str(source)


def is_zarr(p: Path) -> bool:
    return p.is_dir() and (p.suffix.lower() == ".zarr" or (p / ".zgroup").exists() or (p / "zarr.json").exists())


def resolve(source) -> tuple[list[str], bool]:
    """(paths, is_zarr) of a source; FlowError when nothing is there."""
    if isinstance(source, (list, tuple)):
        if not source:
            raise FlowError("an empty list of files was given")
        out = []
        for s in source:
            paths, z = resolve(s)
            if z:
                raise FlowError(f"{s}: a Zarr store cannot be combined with other files; give it alone")
            out.extend(paths)
        return out, False
    s = str(source)
    p = Path(s)
    if len(s) < 4096 and p.exists():
        if is_zarr(p):
            return [s], True
        if p.is_dir():
            files = sorted(str(f) for f in p.iterdir() if f.is_file() and f.suffix.lower() in NETCDF_SUFFIXES)
            if not files:
                raise FlowError(f"{p}: folder has no NetCDF files (*{', *'.join(NETCDF_SUFFIXES)})")
            return files, False
        return [s], False
    if any(c in s for c in "*?["):
        files = sorted(f for f in globmod.glob(os.path.expanduser(s)) if Path(f).is_file() or is_zarr(Path(f)))
        if not files:
            raise FlowError(f"{s}: no files match this pattern")
        return files, False
    raise FlowError(f"{s}: file not found")


def open_one(path: str, zarr: bool, lazy: bool = False):
    """One file or store; ``lazy``: as dask arrays (for combining), else xarray's lazily indexed backend arrays.

    Either way only the values that are indexed are read.
    """
    import xarray as xr

    chunks = {} if lazy else None
    try:
        if zarr:
            return xr.open_dataset(path, engine="zarr", decode_times=False, mask_and_scale=True, chunks=chunks)
        return xr.open_dataset(path, decode_times=False, mask_and_scale=True, chunks=chunks)
    except Exception as e:  # any reader failure is a bad file to the user
        kind = "a Zarr store" if zarr else "NetCDF"
        raise FlowError(f"{path}: cannot be read as {kind} ({type(e).__name__}: {e})") from e


def combine(parts, tdim: str, where: str):
    """Concatenate per-file datasets (already sorted by time) on ``tdim``; one grid for all."""
    import xarray as xr

    if len(parts) == 1:
        return parts[0]
    try:
        return xr.concat(parts, dim=tdim, data_vars="minimal", coords="minimal", compat="override", join="exact")
    except ValueError as e:
        raise FlowError(f"{where}: the files cannot be combined on {tdim!r}: their grids or variables differ "
                        f"({e})") from None
