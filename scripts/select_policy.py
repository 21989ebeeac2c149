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

The rule and the evaluation are :mod:`khalasi_policy.selection` (shared with
``python -m khalasi_policy.sweep``).  Prints, per candidate and flow, success
and mean energy next to A*'s (and the ratio), and whether the target holds;
writes the comparison and every record to ``--out``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from khalasi_policy.backends import BackendError, check_backend
from khalasi_policy.selection import FLOWS, select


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
    ap.add_argument("--backend", choices=("local", "ray"), default="local")
    ap.add_argument("--address", default=None, help="with --backend ray: the cluster to join")
    args = ap.parse_args(argv)
    try:
        check_backend(args.backend, args.address)
    except BackendError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    sel = select(args.policies, seed=args.seed, first_episode=args.first_episode, episodes=args.episodes,
                 workers=args.workers, astar_records=args.astar_records, backend=args.backend, address=args.address)
    want, results = range(args.first_episode, args.first_episode + args.episodes), sel["results"]
    if sel["astar_from"] != "evaluated":
        print(f"A* records from {sel['astar_from']}")
    print(f"seed {args.seed} episodes {want.start}-{want.stop - 1}, vertical, per flow; "
          "energy = mean thrust impulse (N s) of the successful episodes; ratio = candidate / A*")
    print(f"{'policy':60s} " + " ".join(f"{f.split('_')[0]:>22s}" for f in FLOWS) + "  target")
    for i, p in enumerate(args.policies):
        res = results[p]
        if i == 0:
            a_row = " ".join(f"{r['astar_success']:6.0%} {r['astar_energy']:6.0f}{'':9s}"
                             for r in res["flows"].values())
            print(f"{'astar':60s} {a_row}")
        row = " ".join(f"{r['success']:6.0%} {r['energy']:6.0f} ({r['energy'] / r['astar_energy']:4.2f}x)"
                       for r in res["flows"].values())
        print(f"{p[-60:]:60s} {row}  {'MET' if res['meets_target'] else '-'}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({k: sel[k] for k in ("seed", "episodes", "results", "records")}, indent=1))
    met = [p for p, r in results.items() if r["meets_target"]]
    best = sel["best"]
    if met:
        print(f"meets the target: {len(met)}; lowest energy ratio: {best} ({results[best]['energy_ratio']:.2f}x A*)")
    else:
        print(f"none meets the target; best (min success, energy): {best} "
              f"(min success {results[best]['min_success']:.0%}, {results[best]['energy_ratio']:.2f}x A*)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
