"""What every Khalasi node shares: parameter tables, fault handling and ``main()``.

:func:`check_parameter` checks a value against a table the way rclpy would
(used by the mission runner before any node starts).  :func:`guarded` wraps
callbacks so an unexpected exception is counted and, in strict mode
(``strict`` parameter, default ``$KHALASI_STRICT``), stops the node with a
named failure instead of a silent stall; :class:`FaultCounters` publishes a
node's fault counters on ``diagnostics``.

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

import functools
import math
import os
import sys
import traceback

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

RCLError = _rclpy.RCLError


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


#: Parameters every rclpy node has besides its own table.
ROS_PARAMETERS = {"use_sim_time": (False, "use /clock as the node's time", None)}


def _range_text(rng) -> str:
    r = rng[0]
    fmt = (lambda v: str(v)) if isinstance(r.from_value, int) else (lambda v: f"{v:g}")
    return f"{fmt(r.from_value)}..{fmt(r.to_value)}"


def check_parameter(table: dict, name: str, value):
    """The value a node with ``table`` accepts for ``name``, or ValueError saying what it allows.

    Checks what rclpy would refuse at start-up (the name, the type, the
    descriptor's range) before a node is started: an int is widened for a
    float parameter (a params file's ``300`` for a double parameter would
    kill the node), and a float must be finite.
    """
    spec = table.get(name) or ROS_PARAMETERS.get(name)
    if spec is None:
        raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(sorted({*table, *ROS_PARAMETERS}))}")
    default, desc, rng = spec

    def bad(allowed: str):
        return ValueError(f"{name} = {value!r} is not {allowed} ({desc})")

    def one(v, proto):
        if isinstance(proto, bool):
            if not isinstance(v, bool):
                raise bad("true or false")
            return v
        if isinstance(proto, int):
            if isinstance(v, bool) or not isinstance(v, int):
                raise bad("an integer" + (f" in {_range_text(rng)}" if rng else ""))
            return v
        if isinstance(proto, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad("a finite number" + (f" in {_range_text(rng)}" if rng else ""))
            return float(v)
        if isinstance(proto, str):
            if not isinstance(v, str):
                raise bad("a string")
            return v
        raise bad(f"a {type(proto).__name__}")

    if isinstance(default, (list, tuple)):
        if not isinstance(value, (list, tuple)) or not value:
            raise bad(f"a non-empty list like {list(default)}")
        return [one(v, default[0]) for v in value]
    out = one(value, default)
    if rng is not None and not isinstance(out, (bool, str)):
        r = rng[0]
        if not r.from_value <= out <= r.to_value:
            raise bad(f"in {_range_text(rng)}")
    return out


# --------------------------------------------------------------------------- strict mode

#: Exit code of a node stopped by an unexpected exception in a callback (strict mode).
CALLBACK_FAILURE_CODE = 3
#: Environment variable giving the ``strict`` parameter's default (1 / true: strict).
STRICT_ENV = "KHALASI_STRICT"


def strict_default() -> bool:
    """The ``strict`` parameter's default: ``$KHALASI_STRICT`` (the tests and lockstep missions set it)."""
    return os.environ.get(STRICT_ENV, "").strip().lower() in ("1", "true", "yes", "on")


STRICT_PARAMETER = ("strict", "an unexpected exception in a callback stops the node with a named failure "
                    f"(exit {CALLBACK_FAILURE_CODE}) instead of being logged and counted (default: "
                    f"${STRICT_ENV})")


class CallbackFailure(RuntimeError):
    """An unexpected exception in a callback of a strict node (the message names node and callback)."""


def guarded(where: str):
    """Decorate a node callback so no unexpected exception leaves it unnoticed.

    Expected bad input is handled inside the callback (counted, logged, a safe
    output).  Anything else is a bug: it is counted in the node's
    ``faults["callback_errors"]``; a node with ``strict`` True raises
    :class:`CallbackFailure` (``run_node`` turns it into one fatal line naming
    the node and the callback, the traceback and exit code
    :data:`CALLBACK_FAILURE_CODE`, so a lockstep graph fails at once instead of
    stalling), otherwise it logs the error (rate-limited) and carries on.
    The node needs ``strict`` (bool) and ``faults`` (a Counter).
    """
    def deco(fn):
        @functools.wraps(fn)
        def wrapper(self, *args, **kwargs):
            try:
                return fn(self, *args, **kwargs)
            except CallbackFailure:
                raise
            except Exception as err:  # the point: nothing unexpected passes silently
                self.faults["callback_errors"] += 1
                if self.strict:
                    raise CallbackFailure(f"{self.get_name()}: unexpected {type(err).__name__} in {where}: "
                                          f"{err}") from err
                self.get_logger().error(f"{where} failed ({self.faults['callback_errors']} callback errors so "
                                        f"far): {err!r}", throttle_duration_sec=5.0)
        return wrapper
    return deco


class KindThrottle:
    """Rate-limited logging per kind of event: one kind never hides another.

    rclpy throttles per call site, so two faults logged through one helper
    share one budget; here each ``kind`` has its own, and the next line of a
    kind says how many were suppressed since its last.
    """

    def __init__(self, logger, period: float = 5.0):
        from collections import Counter

        self.logger = logger
        self.period = float(period)
        self._last: dict[str, float] = {}
        self._suppressed = Counter()

    def warn(self, kind: str, text: str) -> bool:
        """Log ``text`` unless ``kind`` was logged less than ``period`` s ago; True if logged."""
        import time

        now = time.monotonic()
        last = self._last.get(kind)
        if last is not None and now - last < self.period:
            self._suppressed[kind] += 1
            return False
        extra = f" (+{self._suppressed[kind]} similar)" if self._suppressed[kind] else ""
        self._suppressed[kind] = 0
        self._last[kind] = now
        self.logger.warning(text + extra)
        return True


#: wall s between two looks at a node's publishers' matched subscriptions (FaultCounters ``links``)
LINK_POLL_S = 0.1


class FaultCounters:
    """A node's fault counters, published on ``diagnostics`` when one changes.

    ``counts`` starts with every key of ``keys`` at 0 (plus ``callback_errors``
    for :func:`guarded`); a wall-clock timer publishes them at most every
    ``period`` s when something changed, and :meth:`publish` sends them at once
    (at start-up and shutdown).  Stamped with the node's clock (sim time under
    ``use_sim_time``).  ``links`` (topic -> publisher) adds each publisher's
    matched-subscription count as the ``khalasi/<node>/links`` status, checked
    every :data:`LINK_POLL_S` and sent when one changes: a reliable, volatile
    writer drops a sample for a reader it has not matched yet, so whoever
    starts the clock must know the writers' side (the readers' counts say
    nothing about it).
    """

    def __init__(self, node, keys, period: float = 1.0, counts=None, links=None):
        from collections import Counter

        from rclpy.clock import Clock, ClockType

        from . import contract as c

        self._c = c
        self.node = node
        self.counts = Counter() if counts is None else counts   # a node's own Counter may be shared
        for k in (*keys, "callback_errors"):
            self.counts.setdefault(k, 0)
        self.pub = c.make_publisher(node, c.DIAGNOSTICS)
        self.links = dict(links or {})
        self._sent = None
        self._sent_links = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(float(period), self._tick, clock=steady)
        if self.links:
            node.create_timer(LINK_POLL_S, self._watch_links, clock=steady)
        self.publish()

    def matched(self) -> dict[str, int]:
        """topic -> subscriptions its publisher has matched now."""
        return {t: int(p.get_subscription_count()) for t, p in self.links.items()}

    def _tick(self) -> None:
        if dict(self.counts) != self._sent:
            self.publish()

    def _watch_links(self) -> None:
        if self.matched() != self._sent_links:
            self.publish()

    def publish(self) -> None:
        if not self.node.context.ok():      # shutting down after Ctrl-C / SIGTERM: nothing can go out
            return
        ns = max(0, self.node.get_clock().now().nanoseconds)
        links = self.matched() if self.links else None
        self.pub.publish(self._c.faults_to_msg(self._c.time_from_ns(ns), self.node.get_name(), self.counts, links))
        self._sent = dict(self.counts)
        self._sent_links = links


def spin_to_shutdown(spin, context=None) -> None:
    """Run ``spin()`` (an executor's spin, or a loop of ``spin_once``) and return quietly when the
    context is shut down (Ctrl-C / SIGTERM); any other error propagates.

    rclpy raises ``ExternalShutdownException`` for that, but a signal whose handler shuts the
    context down while the executor is building its wait set surfaces as ``RCLError`` ("the given
    context is not valid") instead: an rclpy race, seen under CI load.  Such an error counts as a
    stop only when the context really is shut down, so a genuine rcl failure is still reported.
    """
    try:
        spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok(context=context):
            raise


def run_node(factory, logger_name: str, fatal: tuple = (ValueError,), fatal_code: int = 2, args=None,
             before_destroy=None) -> int:
    """Init, build the node with ``factory()``, spin, shut down; see module docstring."""
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = factory()
        spin_to_shutdown(lambda: rclpy.spin(node))
    except KeyboardInterrupt:       # during start-up, before the spin
        pass
    except CallbackFailure as err:  # a bug under strict mode: name it, show where, stop
        traceback.print_exception(err.__cause__ or err, file=sys.stderr)
        rclpy.logging.get_logger(logger_name).fatal(f"callback failure: {err}")
        code = CALLBACK_FAILURE_CODE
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
