"""What every Khalasi node shares: parameter tables with descriptors and ``main()``.

A node lists its parameters once as ``{name: (default, description, range)}``
(range from :func:`frange` / :func:`irange`, or None);
:func:`declare_parameter_table` declares them read-only with a
``ParameterDescriptor`` (so rclpy itself refuses out-of-range values) and
returns their values.  :func:`run_node` is the rclpy-example ``main()``: init
with the command line, spin, exit 0 on Ctrl-C / SIGTERM, report start-up
errors in one fatal log line with an exit code instead of a traceback, and
always shut down cleanly.
"""
from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException


def frange(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


def irange(lo: int, hi: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]


def declare_parameter_table(node, table: dict) -> dict:
    """Declare ``table``'s parameters (read-only, described, ranged); return their values."""
    for name, (default, desc, rng) in table.items():
        d = ParameterDescriptor(description=desc, read_only=True)
        if rng is not None:
            if isinstance(rng[0], FloatingPointRange):
                d.floating_point_range = rng
            else:
                d.integer_range = rng
        node.declare_parameter(name, default, d)
    return {name: node.get_parameter(name).value for name in table}


def run_node(factory, logger_name: str, fatal: tuple = (ValueError,), fatal_code: int = 2, args=None,
             before_destroy=None) -> int:
    """Init, build the node with ``factory()``, spin, shut down; see module docstring."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except fatal as err:  # bad parameters or configuration: say so, exit, no traceback
        rclpy.logging.get_logger(logger_name).fatal(str(err))
        code = fatal_code
    finally:
        if node is not None:
            if before_destroy is not None:
                before_destroy(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
