"""Choose a training snapshot against the policy target on held-out episodes.

    python scripts/select_policy.py runs/r14/snapshots/policy_*.pt --workers 2 --out runs/select/r14.json

The target (vertical spawn, 20 episodes per cylinder flow): success >= 90 % in
each flow and mean thrust impulse of the successful episodes below A*'s on the
same episodes.  The training run's own evaluation (10 episodes per flow, seeds
10_000+) is too noisy to pick a snapshot, and the reported figure uses seed 0
episodes 0-19, so selection runs on a disjoint set: seed 0 episodes 20-49 by
default (episode i of seed s has seed s + i).  A*'s records for them are read
from ``results/paper_records.json`` (Table II runs A* on seed 0 episodes 0-49),
or evaluated when absent there.

Prints, per candidate and flow, success and mean energy next to A*'s (and the
ratio), and whether the target holds; writes the comparison and every record
to ``--out``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from khalasi_policy.evaluate import run_jobs

FLOWS = ("single_cylinder", "double_cylinder", "oscillating_cylinder")


def by_flow(records, controller):
    out = {}
    for r in records:
        if r["controller"] == controller:
            out.setdefault(r["flow"], {})[r["episode_index"]] = r
    return out


def compare(cand: dict, astar: dict) -> dict:
    """Per flow: success, mean energy of successes, A*'s, paired energies; and whether the target holds."""
    rows, ok = {}, True
    for flow in FLOWS:
        c, a = cand[flow], astar[flow]
        succ = float(np.mean([r["success"] for r in c.values()]))
        e_c = [r["thrust_impulse"] for r in c.values() if r["success"]]
        e_a = [r["thrust_impulse"] for r in a.values() if r["success"]]
        both = [i for i in c if c[i]["success"] and a.get(i, {}).get("success")]
        row = {"success": succ, "energy": float(np.mean(e_c)) if e_c else float("nan"),
               "astar_success": float(np.mean([r["success"] for r in a.values()])),
               "astar_energy": float(np.mean(e_a)) if e_a else float("nan"),
               "paired_n": len(both),
               "paired_energy": float(np.mean([c[i]["thrust_impulse"] for i in both])) if both else float("nan"),
               "paired_astar": float(np.mean([a[i]["thrust_impulse"] for i in both])) if both else float("nan")}
        row["meets"] = bool(succ >= 0.9 and row["energy"] < row["astar_energy"])
        ok &= row["meets"]
        rows[flow] = row
    return {"flows": rows, "meets_target": bool(ok),
            "min_success": min(r["success"] for r in rows.values()),
            "energy_ratio": float(np.mean([r["energy"] / r["astar_energy"] for r in rows.values()]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policies", nargs="+", help="policy files (snapshots, best.pt, a shipped name)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--first-episode", type=int, default=20)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="JSON with every record and comparison")
    ap.add_argument("--astar-records", type=Path, default=Path("results/paper_records.json"),
                    help="records JSON holding A* on these episodes (else A* is evaluated)")
    args = ap.parse_args(argv)
    want = range(args.first_episode, args.first_episode + args.episodes)
    astar_recs = []
    if args.astar_records.exists():
        blob = json.loads(args.astar_records.read_text())
        if blob.get("seed") == args.seed:
            astar_recs = [r for r in blob["records"] if r["controller"] == "astar" and r["layout"] == "vertical"
                          and r["flow"] in FLOWS and r["episode_index"] in want]
    if len(astar_recs) != len(FLOWS) * args.episodes:
        astar_recs, _ = run_jobs([("astar", f, "vertical") for f in FLOWS], args.episodes, seed=args.seed,
                                 workers=args.workers, desc="astar", first_episode=args.first_episode)
    else:
        print(f"A* records from {args.astar_records}")
    jobs = [(c, f, "vertical") for c in args.policies for f in FLOWS]
    records, _ = run_jobs(jobs, args.episodes, seed=args.seed, workers=args.workers, desc="select",
                          first_episode=args.first_episode)
    records = astar_recs + records
    astar = by_flow(records, "astar")
    results = {}
    print(f"seed {args.seed} episodes {want.start}-{want.stop - 1}, vertical, per flow; energy = mean thrust impulse (N s) "
          "of the successful episodes; ratio = candidate / A*")
    print(f"{'policy':60s} " + " ".join(f"{f.split('_')[0]:>22s}" for f in FLOWS) + "  target")
    for p in args.policies:
        res = compare(by_flow(records, p), astar)
        if not results:
            a_row = " ".join(f"{r['astar_success']:6.0%} {r['astar_energy']:6.0f}{'':9s}" for r in res["flows"].values())
            print(f"{'astar':60s} {a_row}")
        results[p] = res
        row = " ".join(f"{r['success']:6.0%} {r['energy']:6.0f} ({r['energy'] / r['astar_energy']:4.2f}x)"
                       for r in res["flows"].values())
        print(f"{p[-60:]:60s} {row}  {'MET' if res['meets_target'] else '-'}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"seed": args.seed, "episodes": list(want), "results": results,
                                        "records": [{k: v for k, v in r.items() if k != "trajectory"}
                                                    for r in records]}, indent=1))
    met = [p for p, r in results.items() if r["meets_target"]]
    if met:
        best = min(met, key=lambda p: results[p]["energy_ratio"])
        print(f"meets the target: {len(met)}; lowest energy ratio: {best} ({results[best]['energy_ratio']:.2f}x A*)")
    else:
        best = max(results, key=lambda p: (results[p]["min_success"], -results[p]["energy_ratio"]))
        print(f"none meets the target; best (min success, energy): {best} "
              f"(min success {results[best]['min_success']:.0%}, {results[best]['energy_ratio']:.2f}x A*)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
