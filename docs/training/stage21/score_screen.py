"""Stage 21's screen, scored by its rule (docs/generalisation.md): per set, episodes reached by each controller,
their failures, and the mean impulse over the episodes every controller reached, with the ratio to the shipped
policy's (``khalasi``, listed first).

    python docs/training/stage21/score_screen.py runs/s24/stage21/screen_weak runs/s24/stage21/screen_coast
"""
from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np


def score(folder: Path) -> str:
    recs = json.loads((folder / "records.json").read_text())["records"]
    by = {}
    for r in recs:
        by.setdefault(r["controller"], {})[(r["flow"], r["layout"], r["episode_index"])] = r
    names = sorted(by, key=lambda n: (n != "khalasi", n))
    both = set.intersection(*(set(k for k, r in eps.items() if r["success"]) for eps in by.values()))
    lines = [f"### {folder.name} ({len(by[names[0]])} episodes, {len(both)} reached by all)", "",
             "| controller | reached | failures | mean impulse, all reached (N s) | ratio |",
             "|---|---:|---|---:|---:|"]
    ref = None
    for name in names:
        eps = by[name]
        fails = Counter(r["status"] for r in eps.values() if not r["success"])
        mean = float(np.mean([eps[k]["thrust_impulse"] for k in both])) if both else float("nan")
        ref = mean if ref is None else ref
        said = ", ".join(f"{n} {s}" for s, n in sorted(fails.items())) or "-"
        lines.append(f"| {name} | {sum(r['success'] for r in eps.values())} | {said} | {mean:.1f} | {mean / ref:.3f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print("\n\n".join(score(Path(p)) for p in sys.argv[1:]))
