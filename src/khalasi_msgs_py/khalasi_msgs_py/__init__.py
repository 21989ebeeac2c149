"""khalasi_msgs_py: the Khalasi interface contract (see :mod:`khalasi_msgs_py.contract`).

``from khalasi_msgs_py import ODOM, QOS_STREAM, odom_to_msg, ContractError`` etc.
The ROS test/run harness lives in :mod:`khalasi_msgs_py.testing` (import it
explicitly; it is not needed by the nodes).
"""
from . import contract
from .contract import *  # noqa: F401,F403
from .contract import __all__ as _contract_all

__all__ = ["contract", *_contract_all]
