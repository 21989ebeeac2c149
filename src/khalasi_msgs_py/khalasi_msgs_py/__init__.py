"""khalasi_msgs_py: the Khalasi interface contract (see :mod:`khalasi_msgs_py.contract`).

``from khalasi_msgs_py import ODOM, QOS_STREAM, odom_to_msg, ContractError`` etc.
Process supervision (node child processes, an in-process participant) is in
:mod:`khalasi_msgs_py.supervision` and the ROS test harness built on it in
:mod:`khalasi_msgs_py.testing` (import them explicitly; the nodes need neither).
"""
from . import contract
from .contract import *  # noqa: F403 - the package re-exports the contract; its __all__ bounds the names
from .contract import __all__ as _contract_all

__all__ = ["contract", *_contract_all]
