"""Score controllers on the generalist's 150 tuning episodes (docs/generalisation.md, stage 4d's rule).

    python scripts/tuning_score.py runs/s10/tune_vertical runs/s10/tune_wakes [--against NAME]

Each folder holds an ``evaluate`` CLI ``records.json`` (the 90 vertical episodes at seed 5000, the 60 on the
held-out wakes at seed 7000).  Per controller: episodes reached of all, the mean thrust impulse over the reached
episodes (episode-weighted over all folders, as every stage's comparison has been written) and per folder.  The
rule: the highest count reached wins, ties to the lower mean impulse; ``--against`` names the incumbent, which
keeps the place on a full tie.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path


def load(folder: Path) -> list[dict]:
    path = folder / "records.json"
    if not path.exists():
        raise SystemExit(f"tuning_score: no records.json in {folder}")
    return json.loads(path.read_text())["records"]


def score(folders: list[Path]) -> dict[str, dict]:
    """controller -> {reached, episodes, impulse (mean over reached), parts: [(folder, reached, n, impulse)]}."""
    per: dict[str, dict] = defaultdict(lambda: {"reached": 0, "episodes": 0, "impulse_sum": 0.0, "parts": []})
    for folder in folders:
        groups = defaultdict(list)
        for r in load(folder):
            groups[r["controller"]].append(r)
        for name, recs in groups.items():
            ok = [r["thrust_impulse"] for r in recs if r["success"]]
            s = per[name]
            s["reached"] += len(ok)
            s["episodes"] += len(recs)
            s["impulse_sum"] += sum(ok)
            s["parts"].append((folder.name, len(ok), len(recs), sum(ok) / len(ok) if ok else float("nan")))
    for s in per.values():
        s["impulse"] = s["impulse_sum"] / s["reached"] if s["reached"] else float("nan")
    return dict(per)


def winner(scores: dict[str, dict], incumbent: str | None = None) -> str:
    """Highest reached, ties to the lower mean impulse; the incumbent keeps a full tie."""
    def key(name):
        s = scores[name]
        return (-s["reached"], s["impulse"], name != incumbent)
    return min(scores, key=key)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--against", default=None, help="the incumbent controller's name (keeps a full tie)")
    a = ap.parse_args(argv)
    scores = score(a.folders)
    if not scores:
        print("tuning_score: no records", file=sys.stderr)
        return 1
    if a.against is not None and a.against not in scores:
        print(f"tuning_score: --against {a.against!r} is not among {sorted(scores)}", file=sys.stderr)
        return 1
    for name, s in sorted(scores.items(), key=lambda kv: kv[0]):
        parts = " / ".join(f"{f}: {k} of {n} at {imp:.0f}" for f, k, n, imp in s["parts"])
        print(f"{name}: {s['reached']} of {s['episodes']} at {s['impulse']:.0f} N s ({parts})")
    print(f"winner: {winner(scores, a.against)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
