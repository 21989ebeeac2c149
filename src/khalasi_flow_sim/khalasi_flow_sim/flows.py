"""The registry of shipped flows: ``make_flow(name_or_path, **params)``."""
from __future__ import annotations

from pathlib import Path

from .field import FlowError
from .lbm import CylinderFlow, CylinderFlowConfig

CYLINDER_FLOWS = {"single_cylinder": "single", "double_cylinder": "double", "oscillating_cylinder": "oscillating"}
FLOW_NAMES = tuple(CYLINDER_FLOWS) + ("double_gyre", "quad_gyre")


def make_flow(name_or_path, **params):
    """Build a shipped flow by name, or load ocean currents: a NetCDF file, a folder, a glob, a list or a Zarr store.

    Cylinder wakes take any :class:`CylinderFlowConfig` field plus ``progress``
    and ``use_cache``.
    """
    if isinstance(name_or_path, (list, tuple)):            # files of one product, e.g. one per day
        from .netcdf import load_netcdf_flow
        return load_netcdf_flow(list(name_or_path), **params)
    name = str(name_or_path)
    if name in CYLINDER_FLOWS:
        progress = params.pop("progress", True)
        use_cache = params.pop("use_cache", True)
        return CylinderFlow(CylinderFlowConfig(layout=CYLINDER_FLOWS[name], **params),
                            progress=progress, use_cache=use_cache)
    if name.startswith("family:"):
        from .family import make_family_flow
        if params:
            raise FlowError(f"{name}: a family world takes no parameters (its seed draws them), got {sorted(params)}")
        return make_family_flow(name)
    if name.startswith("wake:"):
        from .wake_family import make_wake_flow
        progress = params.pop("progress", True)
        if params:
            raise FlowError(f"{name}: a training wake takes no parameters (its seed draws them), got {sorted(params)}")
        return make_wake_flow(name, progress=progress)
    if name in ("double_gyre", "quad_gyre"):
        from .gyre import GyreFlow
        return GyreFlow.named(name, **params)
    p = Path(name)
    if (p.suffix.lower() in (".nc", ".nc4", ".netcdf", ".cdf", ".zarr") or any(ch in name for ch in "*?[")
            or p.exists()):                                 # a file, a folder of files, a glob or a Zarr store
        from .netcdf import load_netcdf_flow
        return load_netcdf_flow(name, **params)
    raise FlowError(f"unknown flow {name!r}: expected one of {FLOW_NAMES}, 'family:SEED', 'wake:SEED' or a "
                    "NetCDF/Zarr path, folder or glob")
