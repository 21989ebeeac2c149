"""Starting, watching and stopping a Khalasi node graph: what the mission runner (and the tests) use.

:class:`NodeProcess` runs a node as ``python -m pkg.node ...`` in its own
process group with its output in a log file; ``stop()`` tears it down:
SIGINT, then SIGTERM, then SIGKILL of the whole group, so no orphans survive;
an ``atexit`` hook stops any left over.  :class:`RosSession` is an in-process
participant (own ``rclpy.Context``, a node and an executor) with
``spin_until(predicate)``; it takes the domain id from ``ROS_DOMAIN_ID``.

The test harness (:mod:`khalasi_msgs_py.testing`: isolation, ``spawn_node``,
fixtures) builds on these.  They live in this lowest package, beside
:mod:`.node_utils`, because both the mission runner (``khalasi_bringup``) and
the harness need them and ``khalasi_bringup`` depends on every other package.
"""
from __future__ import annotations

import atexit
import os
import signal
import subprocess
import time
import weakref
from pathlib import Path
from typing import Callable, Mapping, Sequence


def _domain_from_env() -> int | None:
    v = os.environ.get("ROS_DOMAIN_ID")
    return int(v) if v not in (None, "") else None


class RosSession:
    """An in-process ROS participant: own Context, one node, a single-threaded executor.

    Use inside :func:`isolated_ros_env` (it takes the domain id from the
    environment).  ``spin_until(pred, timeout)`` spins until ``pred()`` holds.
    """

    def __init__(self, node_name: str = "khalasi_test", domain_id: int | None = None,
                 parameter_overrides=None):
        self.node_name = node_name
        self.domain_id = domain_id
        self.parameter_overrides = parameter_overrides
        self.context = None
        self.node = None
        self.executor = None

    def __enter__(self) -> "RosSession":
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        dom = self.domain_id if self.domain_id is not None else _domain_from_env()
        self.context.init(args=[], domain_id=dom)
        self.node = rclpy.create_node(self.node_name, context=self.context,
                                      parameter_overrides=self.parameter_overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        if self.context is not None:
            self.context.try_shutdown()
            self.context = None

    def add_node(self, node) -> None:
        self.executor.add_node(node)

    def spin_once(self, timeout: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        """Spin until ``predicate()`` is true (returns True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def spin_for(self, seconds: float) -> None:
        """Spin for a wall-clock duration (to check that nothing arrives)."""
        self.spin_until(lambda: False, timeout=seconds)


_LIVE: "weakref.WeakSet[NodeProcess]" = weakref.WeakSet()


class NodeProcess:
    """A node running as ``python -m module`` in its own process group."""

    def __init__(self, argv: Sequence[str], env: Mapping[str, str], log_path: Path):
        self.argv = list(argv)
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.argv, env=dict(env), stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        _LIVE.add(self)

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def log_text(self) -> str:
        """Everything the child wrote so far (stdout and stderr)."""
        if not self._log.closed:
            self._log.flush()
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def _signal_group(self, sig) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT the group, wait; then SIGTERM; then SIGKILL. Returns the exit code."""
        if self.proc.poll() is None:
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
                self._signal_group(sig)
                try:
                    self.proc.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        # Grandchildren (if any) share the group: make sure none outlive us.
        self._signal_group(signal.SIGKILL)
        if not self._log.closed:
            self._log.close()
        _LIVE.discard(self)
        return self.proc.poll()

    def wait(self, timeout: float | None = None) -> int:
        return self.proc.wait(timeout)

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


@atexit.register
def _stop_all() -> None:
    for p in list(_LIVE):
        p.stop(timeout=2.0)


__all__ = ["NodeProcess", "RosSession"]
