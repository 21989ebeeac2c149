"""Scale-out benchmark: the same evaluation episodes on the process pool and on a local Ray, side by side.

    .venv/bin/python benchmarks/scale.py [--controller khalasi] [--flow single_cylinder] [--episodes 120]
                                         [--chunk 10] [--workers 2] [--nodes 1 2 4 8 16 32] [--cpus-per-node N]

* ``--episodes`` vertical-layout episodes of seed 0 in chunks of ``--chunk``
  through :func:`khalasi_policy.evaluate.run_jobs`: once on ``--workers``
  processes (``--backend local``), once as Ray tasks on a local Ray of as many
  CPUs (``--backend ray``; Ray's start-up timed apart).  Episodes/s of each,
  their ratio, and whether the records are identical (they must be).
* Ray's overhead per task: the mean round trip of 200 empty tasks through the
  same :func:`khalasi_policy.backends.ray_map`, and the evaluation's extra wall
  time on Ray over the pool divided by its tasks.
* The projected wall time of the full paper run (its evaluation episodes, counted
  from :func:`khalasi_policy.report.run.evaluation_jobs` at the ``full`` scale) on N
  nodes of ``--cpus-per-node`` CPUs (default: this machine's): the tasks run in
  waves of N x CPUs, each wave as long as a task of the paper's chunk size at
  the measured per-episode cost (a worker's wall time inside ``run_chunk``
  over its episodes) plus the measured per-task overhead, plus Ray's
  start-up.  It assumes every episode costs what this controller's did (the
  other controllers are ~15 % of the paper's episodes) and ignores the
  oracle, which runs apart.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time


def paper_episodes() -> tuple[int, int, int]:
    """(episodes, tasks, episodes per task) of the full paper run's evaluation (both ocean samples included)."""
    from khalasi_policy.report.run import evaluation_jobs
    from khalasi_policy.report.settings import CYLINDERS, OCEAN_FILES, SCALES

    S = SCALES["full"]
    _, episodes = evaluation_jobs("khalasi", "naive", CYLINDERS, ("double_gyre", "quad_gyre", *OCEAN_FILES), S)
    tasks = sum(math.ceil(n / S["chunk"]) for n in episodes.values())
    return sum(episodes.values()), tasks, S["chunk"]


def _noop(i):
    return i


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="khalasi")
    ap.add_argument("--flow", default="single_cylinder")
    ap.add_argument("--episodes", type=int, default=120)
    ap.add_argument("--chunk", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--nodes", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32])
    ap.add_argument("--cpus-per-node", type=int, default=os.cpu_count())
    a = ap.parse_args()

    from khalasi_policy.backends import ray_map, ray_session, require_ray
    from khalasi_policy.evaluate import load_flow, run_jobs

    ray = require_ray()
    load_flow(a.flow)                 # the LBM cache exists before either backend starts
    jobs = [(a.controller, a.flow, "vertical")]
    tasks = math.ceil(a.episodes / a.chunk)
    print(f"{platform.node()}: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start; "
          f"ray {ray.__version__}")
    print(f"{a.episodes} episodes of {a.controller} on {a.flow} (vertical, seed 0), {tasks} tasks of {a.chunk}, "
          f"{a.workers} workers")

    t = time.perf_counter()
    pool_recs, pool_timing = run_jobs(jobs, a.episodes, workers=a.workers, chunk=a.chunk, desc="process pool")
    pool_s = time.perf_counter() - t

    t = time.perf_counter()
    with ray_session(num_cpus=a.workers):
        ray_start_s = time.perf_counter() - t
        t = time.perf_counter()
        ray_recs, _ = run_jobs(jobs, a.episodes, workers=a.workers, chunk=a.chunk, desc="ray", backend="ray")
        ray_s = time.perf_counter() - t
        list(ray_map(_noop, [((i,), {}) for i in range(20)]))          # warm the workers
        t = time.perf_counter()
        n_noop = 200
        list(ray_map(_noop, [((i,), {}) for i in range(n_noop)]))
        noop_ms = 1e3 * (time.perf_counter() - t) / n_noop
    same = json.dumps(pool_recs) == json.dumps(ray_recs)
    print(f"load average at the end: {os.getloadavg()[0]:.1f} (the side-by-side ratio is only as steady as the load)")

    chunk_cpu = sum(v for k, v in pool_timing.items() if k.count("/") == 2) / tasks
    per_episode = chunk_cpu * tasks / a.episodes
    extra_ms = 1e3 * (ray_s - pool_s) / tasks
    print()
    print("| backend | wall (s) | episodes/s | relative |")
    print("|---|---:|---:|---:|")
    print(f"| process pool ({a.workers} processes) | {pool_s:.1f} | {a.episodes / pool_s:.2f} | 1.00 |")
    print(f"| Ray, local ({a.workers} CPUs) | {ray_s:.1f} | {a.episodes / ray_s:.2f} | {pool_s / ray_s:.2f} |")
    print()
    print(f"records identical: {same}")
    print(f"Ray start-up (local, {a.workers} CPUs): {ray_start_s:.1f} s")
    print(f"Ray overhead per task: {noop_ms:.2f} ms per empty task (round trip, {n_noop} tasks); "
          f"the evaluation's extra wall on Ray over the pool: {extra_ms:.0f} ms per task ({tasks} tasks)")
    print(f"measured cost: {chunk_cpu:.1f} s per chunk of {a.chunk} (wall inside run_chunk), "
          f"{per_episode:.2f} worker-s per episode")

    try:
        n_paper, paper_tasks, paper_chunk = paper_episodes()
    except ImportError as e:
        print(f"(no projection: the paper run's episode count is not importable: {e})")
        return
    print()
    task_s = per_episode * paper_chunk + noop_ms / 1e3
    print(f"projected full paper run: {n_paper} evaluation episodes in {paper_tasks} tasks of {paper_chunk} "
          f"(khalasi_policy.report, full scale); {a.cpus_per_node} CPUs per node, every episode at "
          f"{per_episode:.2f} s, {task_s:.1f} s per task, {ray_start_s:.0f} s start-up")
    print("| nodes | CPUs | waves | projected wall |")
    print("|---:|---:|---:|---:|")
    for n in a.nodes:
        cpus = n * a.cpus_per_node
        waves = math.ceil(paper_tasks / cpus)
        wall = waves * task_s + ray_start_s
        print(f"| {n} | {cpus} | {waves} | {wall / 60:.1f} min |")


if __name__ == "__main__":
    main()
