"""Flow fields for Khalasi: cylinder wakes (lattice Boltzmann), gyres, NetCDF currents.

Every flow implements the interface in :mod:`khalasi_flow_sim.field`; build the
shipped ones with :func:`make_flow`.
"""
from .field import Chart, FlowError, FlowField, chart_raster, check_flow, inside, is_water, peak_speed, phase_period
from .flows import FLOW_NAMES, make_flow
from .gridded import GriddedFlow
from .gyre import GyreFlow
from .lbm import CylinderFlow, CylinderFlowConfig

__all__ = ["FLOW_NAMES", "Chart", "CylinderFlow", "CylinderFlowConfig", "FlowError", "FlowField", "GriddedFlow",
           "GyreFlow", "chart_raster", "check_flow", "inside", "is_water", "make_flow", "peak_speed", "phase_period"]
