"""Two feasibility references side by side, from a generalisation benchmark's chunk store.

    python scripts/compare_references.py results/generalisation_n20/chunks.jsonl [--old astar] [--new astar_los]

Per case: the episodes both references flew, how many each reached, and the median ratio new / old of the
thrust impulse on the episodes both reached (docs/generalisation.md, "The feasibility reference").  Reads the
store only; a chunk store keeps every controller's chunks, so the old reference's stay there after a switch.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from khalasi_policy.chunk_store import ChunkStore


def load_records(path: Path) -> dict:
    """{(case, controller without its file hash): {episode_index: record}} from a chunks.jsonl."""
    out: dict = {}
    for key, records in ChunkStore(path).items():
        cell = out.setdefault((key["case"]["name"], key["controller"].split("@")[0]), {})
        for r in records:
            cell[int(r["episode_index"])] = r
    return out


def compare(records: dict, old: str, new: str) -> list[dict]:
    """One row per case the new reference flew: episodes, reached by each, median impulse ratio."""
    rows = []
    for case in dict.fromkeys(c for c, _ in records):
        a, b = records.get((case, old), {}), records.get((case, new), {})
        eps = sorted(set(a) & set(b))
        if not eps:
            continue
        both = [i for i in eps if a[i]["success"] and b[i]["success"]]
        ratios = [b[i]["thrust_impulse"] / a[i]["thrust_impulse"] for i in both]
        ratio = float(np.median(ratios)) if ratios else float("nan")
        rows.append({"case": case, "episodes": len(eps), "old": sum(a[i]["success"] for i in eps),
                     "new": sum(b[i]["success"] for i in eps), "ratio": ratio})
    return rows


def markdown(rows: list[dict], old: str, new: str) -> str:
    md = [f"| case | episodes | `{old}` reached | `{new}` reached | `{new}` / `{old}` impulse, both reached (median) |",
          "|---|---:|---:|---:|---:|"]
    md += [f"| {r['case']} | {r['episodes']} | {r['old']} | {r['new']} | {r['ratio']:.3f} |" for r in rows]
    md.append(f"| all | {sum(r['episodes'] for r in rows)} | {sum(r['old'] for r in rows)} | "
              f"{sum(r['new'] for r in rows)} | |")
    return "\n".join(md) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("chunks", type=Path)
    ap.add_argument("--old", default="astar")
    ap.add_argument("--new", default="astar_los")
    args = ap.parse_args(argv)
    if not args.chunks.is_file():
        print(f"error: {args.chunks}: no such chunk store", file=sys.stderr)
        return 2
    rows = compare(load_records(args.chunks), args.old, args.new)
    if not rows:
        print(f"error: {args.chunks}: no episode flown by both {args.old} and {args.new}", file=sys.stderr)
        return 2
    sys.stdout.write(markdown(rows, args.old, args.new))
    return 0


if __name__ == "__main__":
    sys.exit(main())
