"""Sliding-window GPR reconstruction of the local flow (see :mod:`khalasi_gpr.reconstructor`)."""
from .reconstructor import BatchedFlowReconstructor, FlowReconstructor, GPRConfig

__all__ = ["BatchedFlowReconstructor", "FlowReconstructor", "GPRConfig"]
