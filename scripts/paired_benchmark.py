"""A candidate against the incumbent on one benchmark run, episode by episode (stage 8c's shipping clause).

    python scripts/paired_benchmark.py runs/stage8/confirm/generalisation_records.json \
        --incumbent khalasi --candidate runs/stage8/deadline0.8.pt

Reads a ``khalasi_policy.generalisation`` records file in which both controllers and the reference (A*) flew the
same episodes.  Per case: the feasible episodes (the reference reached them), each controller's successes there,
and on the episodes all three reached the median of the per-episode thrust-impulse ratio candidate / incumbent.
The verdict (docs/generalisation.md, stage 8c): the candidate replaces the incumbent if (i') its feasible successes
are at least the incumbent's in total and in no case fewer by more than ``--case-slack``, and (ii') the paired
median is at most ``--pooled`` over all cases' episodes together and at most ``--per-case`` in every case.  Unlike
comparing each controller's median ratio to A* over the episodes it reached, the pairing does not charge a
candidate for the hard episodes only it reaches.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from khalasi_policy.generalisation import REFERENCE, feasible_episodes, impulse_ratios


def paired(records: list[dict], incumbent: str, candidate: str, reference: str = REFERENCE) -> dict[str, dict]:
    """case -> {feasible, incumbent, candidate (successes on feasible episodes), ratios (paired, list)}.

    Feasible and the paired ratios are the benchmark's own definitions (``generalisation.feasible_episodes``,
    ``impulse_ratios``), here with the incumbent in the reference's place."""
    by: dict[tuple, list[dict]] = defaultdict(list)
    for r in records:
        by[(r["case"], r["controller"])].append(r)
    out = {}
    for case in sorted({r["case"] for r in records}):
        ref, inc, cand = (by[(case, c)] for c in (reference, incumbent, candidate))
        if not inc or not cand or not ref:
            raise ValueError(f"case {case}: {reference}, {incumbent} and {candidate} must all have flown it")
        feasible = feasible_episodes(ref)
        inc, cand = ([r for r in side if r["episode_index"] in feasible] for side in (inc, cand))
        out[case] = {"feasible": len(feasible), "incumbent": sum(r["success"] for r in inc),
                     "candidate": sum(r["success"] for r in cand), "ratios": impulse_ratios(cand, inc)}
    return out


def verdict(per: dict[str, dict], case_slack: int = 1, pooled: float = 1.0, per_case: float = 1.05) -> dict:
    """The clause's parts and whether the candidate replaces the incumbent."""
    total_inc = sum(p["incumbent"] for p in per.values())
    total_cand = sum(p["candidate"] for p in per.values())
    worst_loss = max(p["incumbent"] - p["candidate"] for p in per.values())
    all_ratios = [x for p in per.values() for x in p["ratios"]]
    pooled_median = float(np.median(all_ratios)) if all_ratios else float("nan")
    case_medians = {c: float(np.median(p["ratios"])) for c, p in per.items() if p["ratios"]}
    worst_case = max(case_medians, key=case_medians.get) if case_medians else None
    success_ok = total_cand >= total_inc and worst_loss <= case_slack
    impulse_ok = pooled_median <= pooled and (worst_case is None or case_medians[worst_case] <= per_case)
    return {"total_incumbent": total_inc, "total_candidate": total_cand, "worst_loss": worst_loss,
            "pooled_median": pooled_median, "case_medians": case_medians, "worst_case": worst_case,
            "success_ok": success_ok, "impulse_ok": impulse_ok, "replace": success_ok and impulse_ok}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("records", type=Path, help="a generalisation_records.json")
    ap.add_argument("--incumbent", default="khalasi")
    ap.add_argument("--candidate", required=True)
    ap.add_argument("--reference", default="astar_los")
    ap.add_argument("--case-slack", type=int, default=1, help="successes a case may lose")
    ap.add_argument("--pooled", type=float, default=1.0, help="the most the pooled paired median may be")
    ap.add_argument("--per-case", type=float, default=1.05, help="the most any case's paired median may be")
    a = ap.parse_args(argv)
    try:
        records = json.loads(a.records.read_text())["records"]
        per = paired(records, a.incumbent, a.candidate, a.reference)
    except (OSError, KeyError, ValueError) as e:
        print(f"paired_benchmark: {a.records}: {e}", file=sys.stderr)
        return 1
    v = verdict(per, a.case_slack, a.pooled, a.per_case)
    print(f"| case | feasible | {a.incumbent} | {a.candidate} | paired "
          f"| median impulse {a.candidate} / {a.incumbent} |")
    print("|---|---:|---:|---:|---:|---:|")
    for case, p in per.items():
        med = f"{v['case_medians'][case]:.4f}" if case in v["case_medians"] else "-"
        print(f"| {case} | {p['feasible']} | {p['incumbent']} | {p['candidate']} | {len(p['ratios'])} | {med} |")
    print(f"\n(i') feasible successes {v['total_candidate']} against {v['total_incumbent']}, a case losing at most "
          f"{v['worst_loss']} (slack {a.case_slack}): {'met' if v['success_ok'] else 'NOT met'}")
    print(f"(ii') paired median pooled {v['pooled_median']:.4f} (at most {a.pooled}), highest case "
          f"{v['worst_case']} {v['case_medians'].get(v['worst_case'], float('nan')):.4f} (at most {a.per_case}): "
          f"{'met' if v['impulse_ok'] else 'NOT met'}")
    print(f"verdict: {'replace' if v['replace'] else 'keep'} {a.incumbent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
