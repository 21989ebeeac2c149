"""The Ray backend on a two-node cluster: a head and a worker node that joins it by address.

Both nodes run on this machine (``ray start --block`` subprocesses, 1 CPU each,
in their own temp dir, stopped by the fixture); the drivers are subprocesses
that join with ``--address`` as a user's would.  Token authentication is off
for this throwaway cluster (a real cluster shares its token, see Ray's docs).
"""
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from khalasi_policy.evaluate import run_jobs

pytest.importorskip("ray")
pytestmark = pytest.mark.slow
RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    env = {**os.environ, "RAY_AUTH_MODE": "disabled"}
    env.pop("KHALASI_CACHE", None)                     # the nodes get it from the driver, or not at all
    tmp = tempfile.mkdtemp(prefix="kray", dir="/tmp")  # short: Ray's socket paths must fit in 107 bytes
    addr = f"127.0.0.1:{_free_port()}"
    common = ["--num-cpus=1", "--disable-usage-stats", "--node-ip-address=127.0.0.1", "--block"]
    procs = []
    try:
        procs.append(subprocess.Popen([RAY, "start", "--head", f"--port={addr.split(':')[1]}", f"--temp-dir={tmp}",
                                       "--include-dashboard=false", *common], env=env,
                                      stdout=open(f"{tmp}/head.log", "w"), stderr=subprocess.STDOUT))
        for _ in range(60):
            if subprocess.run([RAY, "status", f"--address={addr}"], env=env, capture_output=True).returncode == 0:
                break
            assert procs[0].poll() is None, Path(f"{tmp}/head.log").read_text()[-2000:]
            time.sleep(1)
        procs.append(subprocess.Popen([RAY, "start", f"--address={addr}", *common], env=env,
                                      stdout=open(f"{tmp}/worker.log", "w"), stderr=subprocess.STDOUT))
        yield addr, env
    finally:
        for p in reversed(procs):          # SIGTERM: `ray start --block` stops the processes it started
            p.terminate()
        for p in procs:
            try:
                p.wait(60)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(tmp, ignore_errors=True)


NODES = """
import json, os, sys, time
from khalasi_policy.backends import ray_session
with ray_session(sys.argv[1]) as ray:
    for _ in range(60):                    # the worker node may still be joining
        if sum(n["Alive"] for n in ray.nodes()) == 2:
            break
        time.sleep(1)
    @ray.remote(num_cpus=1)
    def where():
        time.sleep(1.0)
        return ray.get_runtime_context().get_node_id(), os.environ.get("KHALASI_CACHE")
    print(json.dumps([sum(n["Alive"] for n in ray.nodes()), ray.get([where.remote() for _ in range(6)])]))
"""


def test_worker_node_joins_and_tasks_see_the_drivers_cache_folder(cluster, tmp_path):
    addr, env = cluster
    cache = str(tmp_path / "cache")
    r = subprocess.run([sys.executable, "-c", NODES, addr], env={**env, "KHALASI_CACHE": cache},
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    nodes, where = json.loads(r.stdout.strip().splitlines()[-1])
    assert nodes == 2
    assert len({n for n, _ in where}) == 2                   # both nodes ran tasks
    assert {c for _, c in where} == {cache}                  # on each, the driver's $KHALASI_CACHE


def test_evaluate_cli_joining_the_cluster_gives_the_local_records(cluster, tmp_path):
    addr, env = cluster
    out = tmp_path / "ev"
    r = subprocess.run([sys.executable, "-m", "khalasi_policy.evaluate", "--controllers", "khalasi", "go_to_goal",
                        "--flows", "quad_gyre", "--layouts", "random", "--episodes", "2", "--chunk", "1",
                        "--seed", "9", "--max-steps", "60", "--backend", "ray", "--address", addr, "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    on_cluster = json.loads((out / "records.json").read_text())["records"]
    local, _ = run_jobs([("khalasi", "quad_gyre", "random"), ("go_to_goal", "quad_gyre", "random")], 2, seed=9,
                        chunk=1, max_steps=60)
    assert json.dumps(on_cluster) == json.dumps(local)
