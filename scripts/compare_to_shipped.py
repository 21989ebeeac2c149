"""A policy's records against the shipped policy's and A*'s in ``results/paper_records.json``, paired by episode.

    python scripts/compare_to_shipped.py RUN_DIR [RUN_DIR ...] [--paper results/paper_records.json]

Each RUN_DIR holds an ``evaluate`` CLI ``records.json`` run with the paper's seed (0), so its episodes are the
first episodes of the paper's cases.  Per candidate (several in one run folder stay apart), flow and layout: the
episodes both have, success of each, and on episodes both reached the mean ratio of thrust impulse (policy /
shipped, and policy / A* where A* flew them: the vertical energy episodes 0-49).
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np


def load(path: Path) -> list[dict]:
    return json.loads(path.read_text())["records"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--paper", type=Path, default=Path("results/paper_records.json"))
    args = ap.parse_args(argv)
    paper = defaultdict(dict)
    for r in load(args.paper):
        paper[(r["controller"], r["flow"], r["layout"])][r["seed"]] = r
    ours = defaultdict(dict)             # (candidate, flow, layout) -> seed -> record
    for run in args.runs:
        for r in load(run / "records.json"):
            ours[(r["controller"], r["flow"], r["layout"])][r["seed"]] = r
    print("| candidate | flow | layout | episodes | shipped success | candidate success "
          "| impulse / shipped (both reached) | impulse / A* (both reached) |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for (name, flow, layout), recs in sorted(ours.items()):
        ship = paper[("khalasi", flow, layout)]
        astar = paper[("astar", flow, layout)]
        seeds = sorted(set(recs) & set(ship))
        if not seeds:
            continue
        s_ok = np.mean([ship[s]["success"] for s in seeds])
        c_ok = np.mean([recs[s]["success"] for s in seeds])
        both = [s for s in seeds if ship[s]["success"] and recs[s]["success"]]
        rs = np.mean([recs[s]["thrust_impulse"] / ship[s]["thrust_impulse"] for s in both]) if both else np.nan
        ba = [s for s in seeds if s in astar and astar[s]["success"] and recs[s]["success"]]
        ra = np.mean([recs[s]["thrust_impulse"] / astar[s]["thrust_impulse"] for s in ba]) if ba else np.nan
        sa = [s for s in ba if ship[s]["success"]]
        rsa = np.mean([ship[s]["thrust_impulse"] / astar[s]["thrust_impulse"] for s in sa]) if sa else np.nan
        extra = f" (shipped {rsa:.2f}x on {len(sa)})" if sa else ""
        vs_ship = f"{rs:.2f}x on {len(both)}" if both else "-"
        vs_astar = f"{ra:.2f}x on {len(ba)}{extra}" if ba else "- (A* flew none)"
        print(f"| {Path(name).name} | {flow} | {layout} | {len(seeds)} | {100 * s_ok:.0f} % | {100 * c_ok:.0f} % | "
              f"{vs_ship} | {vs_astar} |")


if __name__ == "__main__":
    main()
