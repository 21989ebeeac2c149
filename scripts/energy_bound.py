"""How low can the impulse go? The energy oracle's value on benchmark episodes, next to A*'s and a policy's.

    python scripts/energy_bound.py --case "single_cylinder@0.25U/vertical" --episodes 5 [--first 0] [--cells 5 2.5]
        [--policy khalasi] [--store results/generalisation_n100/chunks.jsonl] [--out FILE.json]
    python scripts/energy_bound.py --render FILE.json [FILE.json ...]     (one markdown table of saved runs)

The issue asks for a thrust impulse of at most 0.85x A*'s on every benchmark case.  Whether any controller
can do that on an episode is what the oracle (:func:`khalasi_policy.oracle.oracle_value`: the minimum impulse
of the relaxed problem, full knowledge of the future flow, free turning, within the episode's step limit) says.
For each of the case's ``--episodes`` episodes from ``--first`` on that A* reached, the stored benchmark records
give the start, goal, start time and A*'s and the policy's impulse; the oracle is solved at each ``--cells`` spacing
(coarse to fine; the split scheme, monotone interpolation).  A coarse level is an estimate, not yet a bound
(``results/oracle.md``: 1-28 % between levels); the table prints every level so the trend is visible.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

#: the issue's energy target: a policy's impulse at most this times A*'s
TARGET = 0.85


def cli_cases(names, prog: str):
    """The benchmark cases ``names`` (None: all) for a script's command line, with a line on stderr for each case
    skipped (an ocean sample not found); None after a one-line error naming ``prog`` for an unknown case."""
    from khalasi_policy.generalisation import benchmark_cases

    try:
        cases, skipped = benchmark_cases(names)
    except ValueError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None
    for name, why in skipped:
        print(f"skipped {name}: {why}", file=sys.stderr)
    return cases


def stored_records(store: Path, case: str) -> dict[str, dict[int, dict]]:
    """controller name -> episode index -> record, for ``case``, from a benchmark chunk store."""
    from khalasi_policy.chunk_store import ChunkStore

    out: dict[str, dict[int, dict]] = {}
    for key, records in ChunkStore(store).items():
        if key["case"]["name"] == case:
            cell = out.setdefault(key["controller"].split("@")[0], {})
            for r in records:
                cell[int(r["episode_index"])] = r
    return out


def render(paths) -> str:
    """One markdown table of saved ``--out`` runs: per episode A*'s impulse, the oracle at its finest cell and the
    policy's, each as a ratio to A*'s; then per case the median of the oracle's ratio and on how many episodes
    it exceeds the issue's target (no controller, whatever it knows, can spend less than the oracle there)."""
    lines = ["| case | episode | A* (N s) | oracle, finest cell (x A*) | the cell before (x A*) | policy (x A*) |",
             "|---|---:|---:|---:|---:|---:|"]
    for path in paths:
        d = json.loads(Path(path).read_text())
        for r in d["rows"]:
            cells = sorted(r["oracle"], key=float)          # finest first
            a = r["astar"]
            fine = r["oracle"][cells[0]]["value"]
            before = f"{r['oracle'][cells[1]]['value'] / a:.2f} ({cells[1]} m)" if len(cells) > 1 else "-"
            pol = f"{r['policy'] / a:.2f}" if r["policy"] is not None else "-"
            lines.append(f"| {d['case']} | {r['episode']} | {a:.0f} | {fine / a:.2f} ({cells[0]} m) | {before} "
                         f"| {pol} |")
    lines.append("")
    for case, episodes in finest_values(paths).items():
        r = np.array([value / astar for _, value, astar in episodes.values()])
        lines.append(f"{case}: oracle / A* median {np.median(r):.2f} over {len(r)} episodes, above {TARGET:g} on "
                     f"{int((r > TARGET).sum())}")
    return "\n".join(lines)


def finest_values(paths) -> dict[str, dict[int, tuple[float, float, float]]]:
    """case -> episode -> (cell m, the oracle's value N s, A*'s impulse N s) at the finest cell any of the saved
    ``--out`` runs ``paths`` solved that episode at, so a run that refines a few episodes overrides the coarser
    one whatever the order of the files."""
    out: dict[str, dict[int, tuple[float, float, float]]] = {}
    for path in paths:
        d = json.loads(Path(path).read_text())
        for r in d["rows"]:
            cell = min(r["oracle"], key=float)
            have = out.setdefault(d["case"], {}).get(int(r["episode"]))
            if have is None or float(cell) < have[0]:
                out[d["case"]][int(r["episode"])] = (float(cell), float(r["oracle"][cell]["value"]), float(r["astar"]))
    return out


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--render"]:
        try:
            print(render(argv[1:]))
        except (OSError, ValueError, KeyError) as e:
            print(f"energy_bound: cannot render: {e}", file=sys.stderr)
            return 2
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", required=True, help="a generalisation-benchmark case name")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--first", type=int, default=0, help="the first episode index (default 0): episodes FIRST .. "
                                                         "FIRST + EPISODES - 1, so runs can split a case")
    ap.add_argument("--cells", type=float, nargs="+", default=[5.0, 2.5], help="oracle cell sizes, m")
    ap.add_argument("--policy", default="khalasi", help="the controller name in the store to set beside A*")
    ap.add_argument("--reference", default="astar_los")
    ap.add_argument("--store", type=Path, default=Path("results/generalisation_n100/chunks.jsonl"))
    ap.add_argument("--out", type=Path, default=None, help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.first < 0:
        ap.error("--episodes must be at least 1 and --first at least 0")

    from khalasi_policy.env import EnvConfig
    from khalasi_policy.generalisation import benchmark_cases, build_flow
    from khalasi_policy.oracle import OracleConfig, oracle_value

    try:
        (case,), _ = benchmark_cases([args.case])
    except ValueError as e:
        print(f"energy_bound: {e}", file=sys.stderr)
        return 2
    recs = stored_records(args.store, case.name)
    if args.reference not in recs or args.policy not in recs:
        print(f"energy_bound: {args.store} has no {args.reference} / {args.policy} records for {case.name}",
              file=sys.stderr)
        return 2
    flow = build_flow(case)
    env = EnvConfig()
    horizon = env.max_steps * env.dt
    rows = []
    for i in range(args.first, args.first + args.episodes):
        ref = recs[args.reference].get(i)
        pol = recs[args.policy].get(i)
        if ref is None or not ref["success"]:
            continue                           # infeasible (A* did not reach): reported apart by the benchmark
        row = {"episode": i, "start": ref["start"], "goal": ref["goal"], "t0": ref["t0"],
               "astar": ref["thrust_impulse"], "astar_steps": ref["steps"],
               "policy": pol["thrust_impulse"] if pol and pol["success"] else None, "oracle": {}}
        for cell in args.cells:
            cfg = OracleConfig(cell=cell, scheme="split", interpolation="monotone")
            t = time.perf_counter()
            val, _ = oracle_value(flow, ref["start"], ref["goal"], float(ref["t0"]), horizon, cfg,
                                  keep_history=False)
            row["oracle"][f"{cell:g}"] = {"value": val, "seconds": time.perf_counter() - t}
            print(f"episode {i}: oracle {val:.0f} N s at {cell:g} m ({time.perf_counter() - t:.0f} s); "
                  f"A* {ref['thrust_impulse']:.0f}", flush=True)
        rows.append(row)
    cells = [f"{c:g}" for c in args.cells]
    print(f"\n{case.name}: oracle value (N s) against A*'s and {args.policy}'s impulse on the same episodes\n")
    print("| episode | A* | " + " | ".join(f"oracle {c} m (x A*)" for c in cells) + f" | {args.policy} (x A*) |")
    print("|---:|---:|" + "---:|" * (len(cells) + 1))
    for r in rows:
        a = r["astar"]
        orc = " | ".join(f"{r['oracle'][c]['value']:.0f} ({r['oracle'][c]['value'] / a:.2f})" for c in cells)
        pol = f"{r['policy']:.0f} ({r['policy'] / a:.2f})" if r["policy"] is not None else "-"
        print(f"| {r['episode']} | {a:.0f} | {orc} | {pol} |")
    fine = cells[-1]
    ratio = np.array([r["oracle"][fine]["value"] / r["astar"] for r in rows])
    if len(ratio):
        print(f"\noracle / A* at {fine} m: median {np.median(ratio):.2f}, range {ratio.min():.2f}-{ratio.max():.2f} "
              f"(n={len(ratio)}; the issue's target is {TARGET:g})")
    if args.out:
        args.out.write_text(json.dumps({"case": case.name, "horizon_s": horizon, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
