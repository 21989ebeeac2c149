"""Pick the generalist candidate by the rule fixed before the runs (docs/generalisation.md).

    python scripts/select_generalist.py runs/khalasi_general runs/khalasi_general_scratch

Each run's ``eval.csv`` holds, per evaluation, the success on 10 vertical episodes per wake and on one episode in
each of its held-out family worlds (row ``family``); a snapshot's key is the success over all those episodes
together, ties to the lower mean impulse (episode-weighted over the rows that reached).  Prints every snapshot's
key and the candidate's ``snapshots/policy_XXXXXXXX.pt``.
"""
from __future__ import annotations

import csv
import sys
from collections import defaultdict
from pathlib import Path

import yaml


def episodes_per_row(run: Path) -> dict:
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    per_flow = int(cfg["train"]["eval_episodes_per_flow"])
    worlds = int((cfg.get("family") or {}).get("eval_worlds", 0))
    return defaultdict(lambda: per_flow, {"family": worlds})


def keys(run: Path) -> list[tuple]:
    n = episodes_per_row(run)
    rows = defaultdict(list)
    with open(run / "eval.csv") as f:
        for r in csv.DictReader(f):
            rows[int(r["env_steps"])].append(r)
    out = []
    for steps, rs in sorted(rows.items()):
        eps = sum(n[r["flow"]] for r in rs)
        succ = sum(float(r["success"]) * n[r["flow"]] for r in rs) / eps
        reached = [(float(r["thrust_impulse_mean"]), float(r["success"]) * n[r["flow"]]) for r in rs
                   if float(r["success"]) > 0]
        imp = sum(i * w for i, w in reached) / max(sum(w for _, w in reached), 1e-9)
        out.append((round(succ, 6), -imp, steps, run))
    return out


def main(argv=None) -> None:
    runs = [Path(a) for a in (argv if argv is not None else sys.argv[1:])]
    allk = []
    for run in runs:
        for succ, nimp, steps, _ in keys(run):
            snap = run / "snapshots" / f"policy_{steps:08d}.pt"
            note = "" if snap.exists() else "(no snapshot)"
            print(f"{run.name:28s} {steps:8d}  success {succ:.3f}  impulse {-nimp:7.1f}  {note}")
            if snap.exists():
                allk.append((succ, nimp, steps, run))
    best = max(allk, key=lambda k: (k[0], k[1]))
    pick = best[3] / "snapshots" / f"policy_{best[2]:08d}.pt"
    print(f"candidate: {pick} (success {best[0]:.3f}, impulse {-best[1]:.1f})")


if __name__ == "__main__":
    main()
