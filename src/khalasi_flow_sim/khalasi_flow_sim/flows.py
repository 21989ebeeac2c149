"""The registry of shipped flows: ``make_flow(name_or_path, **params)``."""
from __future__ import annotations

from pathlib import Path

from .field import FlowError
from .lbm import CylinderFlow, CylinderFlowConfig

CYLINDER_FLOWS = {"single_cylinder": "single", "double_cylinder": "double", "oscillating_cylinder": "oscillating"}
FLOW_NAMES = tuple(CYLINDER_FLOWS) + ("double_gyre", "quad_gyre")


def make_flow(name_or_path, **params):
    """Build a shipped flow by name, or load a NetCDF file by path.

    Cylinder wakes take any :class:`CylinderFlowConfig` field plus ``progress``
    and ``use_cache``.
    """
    name = str(name_or_path)
    if name in CYLINDER_FLOWS:
        progress = params.pop("progress", True)
        use_cache = params.pop("use_cache", True)
        return CylinderFlow(CylinderFlowConfig(layout=CYLINDER_FLOWS[name], **params),
                            progress=progress, use_cache=use_cache)
    if name in ("double_gyre", "quad_gyre"):
        from .gyre import GyreFlow
        return GyreFlow.named(name, **params)
    p = Path(name)
    if p.suffix.lower() in (".nc", ".nc4", ".netcdf", ".cdf") or p.exists():
        from .netcdf import load_netcdf_flow
        return load_netcdf_flow(p, **params)
    raise FlowError(f"unknown flow {name!r}: expected one of {FLOW_NAMES} or a path to a NetCDF file")
