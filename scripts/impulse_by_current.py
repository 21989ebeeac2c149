"""Where a policy's impulse ratio to A* comes from: the benchmark's episodes split by the current along the leg.

    python scripts/impulse_by_current.py [--store results/generalisation_n100/chunks.jsonl] [--policy khalasi]
        [--case "single_cylinder/random" ...] [--threshold 0.05] [--oracle F.json ...]

A case's median impulse / A*'s mixes legs the current helps and legs it opposes, and the two are different
problems: with a following current the cheapest crossing is a slow drift (under the vessel's linear surge
damping the impulse over a leg is c_s x the distance through the water, which the current shortens), against
one it is full way on along the weakest water (the same distance through the water grows as u / (u - c)).
Each episode the policy and A* both reached is classed by the mean current component along its straight
start-goal line at its start time (``along_track_current``: the flow sampled at ``--samples`` points of the
segment, projected on the goal direction): *following* above ``--threshold`` m/s, *opposing* below minus it,
*cross* between.  Per case and class: the episodes, the median ratio and its quartiles, the policy's median
steps over A*'s, and on how many episodes the policy spends at most 0.85x A*'s impulse (the issue's target).
The flows are rebuilt as the benchmark builds them (``generalisation.build_flow``).
With ``--oracle`` (``scripts/energy_bound.py --out`` files) each class also gets the energy oracle's value over
A*'s on its episodes the oracle solved (finest cell): the least any controller can spend there, whatever it knows,
and on how many of them even that is above the issue's 0.85x.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

# the sibling script energy_bound: the chunk store's records by controller, the oracle runs' values, the target
sys.path.insert(0, str(Path(__file__).resolve().parent))
from energy_bound import TARGET, cli_cases, finest_values, stored_records

CLASSES = ("following", "cross", "opposing")


def along_track_current(flow, start, goal, t: float, samples: int = 21) -> float:
    """Mean current component (m/s) along the unit start-goal direction, sampled on the segment at time ``t``;
    NaN where every sample is dry (the flow's NaN) or start and goal coincide."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    d = goal - start
    length = float(np.hypot(*d))
    if not length > 0:
        return float("nan")
    s = np.linspace(0.0, 1.0, int(samples))
    x, y = start[0] + s * d[0], start[1] + s * d[1]
    u, v = flow.velocity(x, y, float(t))
    along = (np.asarray(u, dtype=float) * d[0] + np.asarray(v, dtype=float) * d[1]) / length
    return float(np.nanmean(along)) if np.isfinite(along).any() else float("nan")


def current_class(along: float, threshold: float) -> str:
    """``following`` / ``cross`` / ``opposing`` for a mean along-track current (m/s); NaN counts as cross."""
    if along > threshold:
        return "following"
    if along < -threshold:
        return "opposing"
    return "cross"


def split(pairs, threshold: float) -> dict[str, dict]:
    """Per class: n, the ratio quartiles (policy / A*) and the median step ratio, from
    ``pairs`` = [(along-track current, policy impulse, A* impulse, policy steps, A* steps[, oracle value])];
    where a sixth entry is given (NaN: not solved) also the oracle's median over A*'s and how many exceed
    :data:`TARGET` on the episodes it solved."""
    out = {}
    for name in CLASSES:
        sel = [tuple(p) + (float("nan"),) * (6 - len(p)) for p in pairs if current_class(p[0], threshold) == name]
        rows = np.array(sel, dtype=float).reshape(-1, 6)
        if not len(rows):
            out[name] = {"n": 0}
            continue
        ratio = rows[:, 1] / rows[:, 2]
        q1, med, q3 = np.percentile(ratio, [25, 50, 75])
        out[name] = {"n": len(rows), "median": float(med), "q1": float(q1), "q3": float(q3),
                     "steps": float(np.median(rows[:, 3] / rows[:, 4])), "at_target": int((ratio <= TARGET).sum())}
        solved = np.isfinite(rows[:, 5])
        if solved.any():
            orc = rows[solved, 5] / rows[solved, 2]
            out[name].update(oracle_n=int(solved.sum()), oracle_median=float(np.median(orc)),
                             oracle_above=int((orc > TARGET).sum()))
    return out


def markdown(table: dict[str, dict], all_median: dict[str, float]) -> str:
    oracle = any("oracle_n" in s for cls in table.values() for s in cls.values())
    what = f"n, median (quartiles), steps, at most {TARGET:g}x" + (f"; oracle: median, above {TARGET:g} / solved"
                                                                    if oracle else "")
    lines = ["| case | all: median | " + " | ".join(f"{c}: {what}" for c in CLASSES) + " |",
             "|---|---:|" + "---|" * len(CLASSES)]
    for case, cls in table.items():
        cells = []
        for c in CLASSES:
            s = cls[c]
            cell = ("–" if not s["n"] else
                    f"{s['n']}, {s['median']:.2f}x ({s['q1']:.2f}-{s['q3']:.2f}), {s['steps']:.2f}x, {s['at_target']}")
            if "oracle_n" in s:
                cell += f"; oracle {s['oracle_median']:.2f}x, {s['oracle_above']} / {s['oracle_n']}"
            cells.append(cell)
        lines.append(f"| {case} | {all_median[case]:.2f}x | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def oracle_values(paths) -> dict[str, dict[int, float]]:
    """case -> episode -> the oracle's value (N s) at the finest cell the ``energy_bound.py --out`` files solved."""
    return {case: {e: value for e, (_, value, _) in eps.items()} for case, eps in finest_values(paths).items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--store", type=Path, default=Path("results/generalisation_n100/chunks.jsonl"))
    ap.add_argument("--policy", default="khalasi", help="the controller name in the store (default khalasi)")
    ap.add_argument("--reference", default="astar_los")
    ap.add_argument("--case", action="append", default=None, help="a case name; repeatable (default: all)")
    ap.add_argument("--threshold", type=float, default=0.05, help="m/s along the leg that makes it following "
                                                                   "or opposing (default 0.05)")
    ap.add_argument("--samples", type=int, default=21)
    ap.add_argument("--oracle", type=Path, nargs="+", default=[], help="energy_bound.py --out files to set beside")
    args = ap.parse_args(argv)
    if not args.threshold >= 0 or args.samples < 2:
        ap.error("--threshold must be >= 0 and --samples at least 2")
    from khalasi_policy.generalisation import build_flow

    if not args.store.exists():
        print(f"impulse_by_current: no chunk store at {args.store}", file=sys.stderr)
        return 2
    cases = cli_cases(args.case, "impulse_by_current")
    if cases is None:
        return 2
    try:
        oracle = oracle_values(args.oracle)
    except (OSError, ValueError, KeyError) as e:
        print(f"impulse_by_current: cannot read the oracle runs: {e}", file=sys.stderr)
        return 2
    table, all_median = {}, {}
    for case in cases:
        recs = stored_records(args.store, case.name)
        pol, ref = recs.get(args.policy, {}), recs.get(args.reference, {})
        both = [i for i in sorted(pol) if i in ref and pol[i]["success"] and ref[i]["success"]]
        if not both:
            continue
        flow = build_flow(case)
        solved = oracle.get(case.name, {})
        pairs = [(along_track_current(flow, ref[i]["start"], ref[i]["goal"], float(ref[i]["t0"]), args.samples),
                  pol[i]["thrust_impulse"], ref[i]["thrust_impulse"], pol[i]["steps"], ref[i]["steps"],
                  solved.get(i, float("nan")))
                 for i in both]
        table[case.name] = split(pairs, args.threshold)
        all_median[case.name] = float(np.median([p[1] / p[2] for p in pairs]))
    if not table:
        print(f"impulse_by_current: {args.store} has no episodes both {args.policy} and {args.reference} reached",
              file=sys.stderr)
        return 2
    print(f"{args.policy}'s thrust impulse / {args.reference}'s on the episodes both reached ({args.store}), by the "
          f"mean current along the start-goal line (following > {args.threshold:g} m/s > cross > -{args.threshold:g} "
          f"m/s > opposing); steps: the median of the policy's / {args.reference}'s\n")
    print(markdown(table, all_median))
    return 0


if __name__ == "__main__":
    sys.exit(main())
