"""The fault campaign as a table, and what a lossy sensor costs a lockstep mission.

    python benchmarks/faults.py                 # the campaign (a few seconds): per node, inputs tried /
                                                # survived / counted / safe output, then every row
    python benchmarks/faults.py --missions      # + lockstep missions through the real graph: clean sensor
                                                #   against dropout 0.3 (+ noise 0.01), interleaved, and
                                                #   whether the lossy runs are bit-identical

The missions fly the shipped policy on the single cylinder (seed 0) for ``--steps`` steps (the episode
may end earlier: its own rule), clean / lossy / lossy / clean, so machine load drifts alike over both;
steps/s is the mission runner's (first status to last).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path


def campaign() -> None:
    import logging

    from khalasi_bringup.faults import detail_table, run_campaign, table

    os.environ.setdefault("RCUTILS_LOGGING_SEVERITY_THRESHOLD", "50")
    logging.disable(logging.CRITICAL)
    results = run_campaign()
    print("## Fault campaign (khalasi_bringup.faults, in-process, strict mode)\n")
    print(table(results))
    print(detail_table(results))


def missions(steps: int, flow: str) -> None:
    import numpy as np

    from khalasi_bringup import mission
    from khalasi_bringup.analysis import load_series

    lossy = {"dropout": 0.3, "noise_std": 0.01}
    plan = [("clean", {}), ("dropout 0.3", lossy), ("dropout 0.3", lossy), ("clean", {})]
    rows = []
    with tempfile.TemporaryDirectory(prefix="khalasi-faults-") as tmp:
        for i, (name, sensor) in enumerate(plan):
            sets = {"thrusters": {"max_steps": steps}, **({"flow_sim": sensor} if sensor else {})}
            (r,) = mission.run_mission(flow, 0, None, 1, Path(tmp) / f"run{i}", "khalasi", sets, progress=False,
                                       echo=lambda *a: None)
            od = load_series(r.bag).odom
            rows.append((name, r, od))
            print(f"  {name}: {r.state} after {r.steps} steps, {r.wall_s:.2f} s, {r.steps_per_s:.1f} steps/s, "
                  f"messages complete: {r.complete}", flush=True)
    clean = [r.steps_per_s for n, r, _ in rows if n == "clean"]
    lossy_r = [r.steps_per_s for n, r, _ in rows if n != "clean"]
    a, b = (od for n, _, od in rows if n != "clean")
    same = a.shape == b.shape and bool(np.array_equal(a, b))
    print(f"\n| lockstep mission ({flow}, seed 0, <= {steps} steps) | steps/s (each run) | mean |")
    print("|---|---|---:|")
    print(f"| clean sensor | {', '.join(f'{v:.1f}' for v in clean)} | {np.mean(clean):.1f} |")
    print(f"| dropout 0.3, noise 0.01 m/s | {', '.join(f'{v:.1f}' for v in lossy_r)} | {np.mean(lossy_r):.1f} |")
    print(f"\nlossy / clean speed: {np.mean(lossy_r) / np.mean(clean):.2f} (target >= 0.5); "
          f"the two lossy runs bit-identical (every odometry field): {same}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--missions", action="store_true", help="also run the lossy-sensor missions")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--flow", default="single_cylinder")
    a = ap.parse_args(argv)
    campaign()
    if a.missions:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        missions(a.steps, a.flow)
    return 0


if __name__ == "__main__":
    sys.exit(main())
