"""A ROS domain of its own for each graph on this machine, so separate runs never hear each other.

Two mission runners (or a runner and a test's graph) on one domain would each read the other's topics
(a runner once stopped on the other's final status and reported it as its own; two test graphs once
read each other's odometry).  The mission runner and the test harness
(:func:`khalasi_msgs_py.testing.isolated_ros_env`) both claim their ids here.

:func:`claim_domain_id` takes the first free id from a start drawn from the pid and holds an exclusive
``flock`` on ``<tmp>/khalasi_ros_domains/<id>.lock`` until the block ends: two claimants on one machine
never hold the same id, and one that dies releases its lock with its process (the kernel drops the lock).
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path
from typing import Iterator

# 1..101: the ids whose DDS ports stay below Linux's ephemeral range.
DOMAIN_ID_RANGE = (1, 101)


def lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / "khalasi_ros_domains"


@contextlib.contextmanager
def claim_domain_id(requested: int | None = None) -> Iterator[int]:
    """Yield a domain id held for this block: ``requested`` (taken as is, no lock) or a free one."""
    if requested is not None:
        yield int(requested)
        return
    d = lock_dir()
    d.mkdir(parents=True, exist_ok=True)
    lo, hi = DOMAIN_ID_RANGE
    n = hi - lo + 1
    first = os.getpid() % n
    for i in range(n):
        dom = lo + (first + i) % n
        fd = os.open(d / f"{dom}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            yield dom
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise RuntimeError(f"no free ROS domain id in {lo}..{hi} (locks in {d}); pass --domain-id")


__all__ = ["DOMAIN_ID_RANGE", "claim_domain_id", "lock_dir"]
