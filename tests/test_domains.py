"""ROS domain ids are claimed under a machine-wide lock: no two live graphs (tests or mission runners) share one.

Two test graphs once read each other's odometry in CI: the harness drew its ids at random, so two xdist workers
collided about once in a hundred graph pairs.  The harness and the mission runner now claim from one lock folder.
"""
from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile

import pytest

from khalasi_msgs_py.domains import DOMAIN_ID_RANGE, claim_domain_id, lock_dir
from khalasi_msgs_py.testing import isolated_ros_env

CHILD = ("from khalasi_msgs_py.domains import claim_domain_id\n"
         "try:\n"
         "    with claim_domain_id() as d:\n"
         "        print(d)\n"
         "except RuntimeError as e:\n"
         "    print('none:', e)\n")


@pytest.fixture
def private_locks(tmp_path, monkeypatch):
    """A lock folder of this test's own, here and in the children it starts."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    assert lock_dir() == tmp_path / "khalasi_ros_domains"
    return tmp_path


def _child_claim() -> str:
    return subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ)).stdout.strip()


def test_another_process_gets_only_the_id_nobody_holds(private_locks):
    lo, hi = DOMAIN_ID_RANGE
    with contextlib.ExitStack() as held:
        ids = [held.enter_context(claim_domain_id()) for _ in range(hi - lo + 1)]
        assert sorted(ids) == list(range(lo, hi + 1))               # one process can hold them all, once each
        assert _child_claim().startswith("none: no free ROS domain id")
    with contextlib.ExitStack() as held:
        ids = {held.enter_context(claim_domain_id()) for _ in range(hi - lo)}
        (free,) = set(range(lo, hi + 1)) - ids
        assert _child_claim() == str(free)
    assert _child_claim().isdigit()                                 # released with the block


def test_isolated_graphs_in_one_process_get_distinct_ids_and_restore_the_environment(private_locks, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "42")
    with isolated_ros_env() as a, isolated_ros_env() as b:
        assert a["ROS_DOMAIN_ID"] != b["ROS_DOMAIN_ID"]
        assert os.environ["ROS_DOMAIN_ID"] == b["ROS_DOMAIN_ID"]
        assert os.path.isdir(a["ROS_LOG_DIR"])
    assert os.environ["ROS_DOMAIN_ID"] == "42"
    assert not os.path.exists(a["ROS_LOG_DIR"])                    # the temporary log folder went with the block
    with isolated_ros_env(domain_id=7) as c:                        # a given id is taken as is
        assert c["ROS_DOMAIN_ID"] == "7"
