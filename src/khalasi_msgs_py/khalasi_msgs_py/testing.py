"""Harness for running Khalasi ROS graphs in tests and benchmarks.

Isolation (``isolated_ros_env``): every run gets its own ``ROS_DOMAIN_ID``
(claimed under a lock shared with the mission runner, :mod:`khalasi_msgs_py.domains`),
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
(the loopback has no multicast; the default would go out on eth0) and a
temporary ``ROS_LOG_DIR``, so concurrent runs cannot hear each other and
nothing is written to ``~/.ros``.

``RosSession`` (an in-process participant) and ``NodeProcess`` (a node as a
supervised child process) live in :mod:`khalasi_msgs_py.supervision`, which
the mission runner uses too; they are re-exported here.
``wait_for_subscribers`` / ``wait_for_publishers`` poll the matching counts
instead of sleeping.  ``spawn_node`` starts ``python -m pkg.node --ros-args
...`` as a child with the environment passed through (the ROS wheels re-exec
Python with ``LD_LIBRARY_PATH`` from it) in its own process group, logs to a
file, and ``stop()`` tears it down (see :class:`NodeProcess`).

Example::

    with isolated_ros_env() as env, RosSession("probe") as ros:
        sub = ros.node.create_subscription(...)
        with spawn_node("khalasi_flow_sim.node", params={"flow": "double_gyre"}) as proc:
            assert wait_for_publishers(sub, 1, timeout=10)
            assert ros.spin_until(lambda: got, timeout=10), proc.log_text()

pytest fixtures ``ros_env`` and ``ros_session`` are defined here too; a
``conftest.py`` makes them available with
``from khalasi_msgs_py.testing import ros_env, ros_session``.
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterator, Mapping, Sequence

from .domains import DOMAIN_ID_RANGE, claim_domain_id
from .supervision import NodeProcess, RosSession

ISOLATION_VARS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR", "ROS_STATIC_PEERS")


@contextlib.contextmanager
def isolated_ros_env(domain_id: int | None = None, log_dir: str | os.PathLike | None = None
                     ) -> Iterator[dict[str, str]]:
    """Set the isolation variables in ``os.environ`` for the block, then restore them.

    Yields the variables it set.  Children spawned inside inherit them;
    ``rclpy.init`` / ``Context.init`` inside the block read them.  Without ``domain_id`` the block
    holds a claimed id (:func:`~khalasi_msgs_py.domains.claim_domain_id`): no concurrent test graph or
    mission runner on this machine gets the same one.
    """
    with contextlib.ExitStack() as stack:
        dom = stack.enter_context(claim_domain_id(domain_id))
        if log_dir is None:
            log_dir = stack.enter_context(tempfile.TemporaryDirectory(prefix="khalasi-roslog-"))
        yield stack.enter_context(_environ_set(dom, log_dir))


@contextlib.contextmanager
def _environ_set(domain_id: int, log_dir: str | os.PathLike) -> Iterator[dict[str, str]]:
    saved = {k: os.environ.get(k) for k in ISOLATION_VARS}
    env = {
        "ROS_DOMAIN_ID": str(int(domain_id)),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_LOG_DIR": str(log_dir),
    }
    os.environ.update(env)
    os.environ.pop("ROS_STATIC_PEERS", None)
    try:
        yield dict(env)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _wait_count(count: Callable[[], int], n: int, timeout: float, spin: Callable[[], None] | None) -> bool:
    deadline = time.monotonic() + timeout
    while count() < n:
        if time.monotonic() >= deadline:
            return False
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)
    return True


def wait_for_subscribers(publisher, n: int = 1, timeout: float = 10.0,
                         spin: Callable[[], None] | None = None) -> bool:
    """True once ``publisher`` has matched at least ``n`` subscriptions (False on timeout).

    Matching is done by the middleware's own threads, so no spinning is
    needed; pass ``spin`` (e.g. ``session.spin_once``) to keep callbacks running.
    """
    return _wait_count(publisher.get_subscription_count, n, timeout, spin)


def wait_for_publishers(subscription, n: int = 1, timeout: float = 10.0,
                        spin: Callable[[], None] | None = None) -> bool:
    """True once ``subscription`` has matched at least ``n`` publishers (False on timeout)."""
    return _wait_count(subscription.get_publisher_count, n, timeout, spin)


# --------------------------------------------------------------------------- child processes

def format_param(value) -> str:
    """A Python value as the YAML text ``-p name:=value`` expects.

    Floats always carry a decimal point (``2.0``; ``2`` would be an int and be
    refused by a double parameter); strings that YAML would read as another
    type are quoted.
    """
    import yaml

    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if value == value and value not in (float("inf"), float("-inf")) else (
            ".nan" if value != value else (".inf" if value > 0 else "-.inf"))
    if isinstance(value, str):
        if value == "" or yaml.safe_load(value) != value:
            return "'" + value.replace("'", "''") + "'"
        return value
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_param(v) for v in value) + "]"
    raise TypeError(f"cannot pass {type(value).__name__} as a ROS parameter")


def ros_args(params: Mapping[str, object] | None = None, namespace: str | None = None,
             node_name: str | None = None, remaps: Mapping[str, str] | None = None,
             params_file: str | os.PathLike | None = None, log_level: str | None = None) -> list[str]:
    """The ``--ros-args ...`` list for a node."""
    out = ["--ros-args"]
    if namespace:
        out += ["-r", f"__ns:={namespace}"]
    if node_name:
        out += ["-r", f"__node:={node_name}"]
    for src, dst in (remaps or {}).items():
        out += ["-r", f"{src}:={dst}"]
    if params_file:
        out += ["--params-file", str(params_file)]
    for k, v in (params or {}).items():
        out += ["-p", f"{k}:={format_param(v)}"]
    if log_level:
        out += ["--log-level", log_level]
    return out


def spawn_node(module: str, params: Mapping[str, object] | None = None, *, namespace: str | None = None,
               node_name: str | None = None, remaps: Mapping[str, str] | None = None,
               params_file: str | os.PathLike | None = None, extra_args: Sequence[str] = (),
               env: Mapping[str, str] | None = None, log_path: str | os.PathLike | None = None,
               python: str | None = None) -> NodeProcess:
    """Start ``python -m module [extra_args] --ros-args ...`` with ``os.environ`` passed through.

    ``env`` entries override/extend the inherited environment.  Output goes to
    ``log_path`` (default: a file under ``$ROS_LOG_DIR`` or the temp dir).
    """
    full_env = dict(os.environ)
    full_env.update(env or {})
    full_env.setdefault("PYTHONUNBUFFERED", "1")
    if log_path is None:
        base = Path(full_env.get("ROS_LOG_DIR") or tempfile.gettempdir())
        base.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=module.replace(".", "_") + "-", suffix=".log", dir=base)
        os.close(fd)
        log_path = name
    argv = [python or sys.executable, "-m", module, *extra_args,
            *ros_args(params, namespace, node_name, remaps, params_file)]
    return NodeProcess(argv, full_env, Path(log_path))


def spawn_script(code_or_path: str, args: Sequence[str] = (), *, env: Mapping[str, str] | None = None,
                 log_path: str | os.PathLike | None = None) -> NodeProcess:
    """Start a ``python -c CODE`` (or ``python PATH``) child like :func:`spawn_node`."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    full_env.setdefault("PYTHONUNBUFFERED", "1")
    if log_path is None:
        base = Path(full_env.get("ROS_LOG_DIR") or tempfile.gettempdir())
        base.mkdir(parents=True, exist_ok=True)
        fd, log_path = tempfile.mkstemp(prefix="script-", suffix=".log", dir=base)
        os.close(fd)
    p = Path(code_or_path)
    argv = [sys.executable, str(p)] if p.suffix == ".py" and p.exists() else [sys.executable, "-c", code_or_path]
    return NodeProcess([*argv, *args], full_env, Path(log_path))


# --------------------------------------------------------------------------- pytest fixtures

try:
    import pytest
except ImportError:  # pragma: no cover - the harness also works without pytest
    pytest = None

if pytest is not None:
    @pytest.fixture
    def ros_env(tmp_path):
        """Per-test isolation: unique domain id, LOCALHOST discovery, ROS_LOG_DIR in tmp_path."""
        (tmp_path / "ros_log").mkdir(exist_ok=True)
        with isolated_ros_env(log_dir=tmp_path / "ros_log") as env:
            yield env

    @pytest.fixture
    def ros_session(ros_env):
        """An in-process :class:`RosSession` on the test's isolated domain."""
        with RosSession("khalasi_test") as session:
            yield session


__all__ = ["DOMAIN_ID_RANGE", "NodeProcess", "RosSession", "claim_domain_id", "format_param", "isolated_ros_env",
           "ros_args", "spawn_node", "spawn_script", "wait_for_publishers", "wait_for_subscribers"]
