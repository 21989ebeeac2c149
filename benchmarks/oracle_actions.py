"""How much the oracle's value owes to its action set: finer headings and speed levels, same cell.

    .venv/bin/python benchmarks/oracle_actions.py [--records results/oracle_records.json] [--cell 1.25]
        [--flows single_cylinder ...] [--workers 2]

The relaxed problem lets the vessel take any water velocity with |u| <= 1.2 m/s;
the DP minimises over drift plus ``headings x speeds`` of them (16 x 3 by
default).  A coarser action set can only raise the minimum, so the cell
refinement of ``scripts/converge_oracle.py`` converges a value that sits
above the relaxed problem's by whatever the action set costs.  This prints,
per flow (episode 0 of the records, as the convergence tables), the value at
``--cell`` for the default set, twice the headings and twice the speed levels,
side by side with their ratio to the default (split scheme, monotone; the
cell's own error is the same in each column, so the ratio is the action set's).
"""
from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

SETS = {"16 x 3 (default)": (16, (0.4, 0.8, 1.2)),
        "32 x 3": (32, (0.4, 0.8, 1.2)),
        "16 x 6": (16, (0.2, 0.4, 0.6, 0.8, 1.0, 1.2))}


def _values(flow_name: str, episode: dict, cell: float) -> dict:
    import torch

    from khalasi_policy.oracle import OracleConfig, oracle_value
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluate import load_flow

    torch.set_num_threads(1)
    flow = load_flow(flow_name)
    horizon = EnvConfig().max_steps * EnvConfig().dt
    out = {}
    for name, (headings, speeds) in SETS.items():
        cfg = OracleConfig(cell=cell, time_step=0.5, headings=headings, speeds=speeds, interpolation="monotone",
                           scheme="split")
        val, sol = oracle_value(flow, episode["start"], episode["goal"], episode["t0"], horizon, cfg,
                                keep_history=False)
        out[name] = (val, sol.seconds)
        print(f"{flow_name}: {name}: {val:.1f} N s in {sol.seconds:.0f} s", file=sys.stderr, flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--records", type=Path, default=Path("results/oracle_records.json"))
    ap.add_argument("--cell", type=float, default=1.25)
    ap.add_argument("--flows", nargs="+", default=None)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    try:
        oracle = json.loads(a.records.read_text())["oracle"]
    except (OSError, ValueError, KeyError) as e:
        print(f"{a.records}: not an oracle_records.json of scripts/paper.py --oracle-only ({e})", file=sys.stderr)
        return 1
    flows = a.flows or list(oracle)
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        jobs = {f: pool.submit(_values, f, {k: oracle[f][0][k] for k in ("start", "goal", "t0")}, a.cell)
                for f in flows}
        res = {f: j.result() for f, j in jobs.items()}
    names = list(SETS)
    print(f"\noracle value (N s) by action set, cell {a.cell:g} m, 0.5 s step, split scheme (monotone); "
          "ratio to the default in brackets\n")
    print("| flow | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for f, r in res.items():
        base = r[names[0]][0]
        print(f"| {f} | " + " | ".join(f"{r[n][0]:.1f} ({r[n][0] / base:.3f})" for n in names) + " |")
    print("\nsolve seconds: " + "; ".join(f"{f} " + " / ".join(f"{r[n][1]:.0f}" for n in names)
                                         for f, r in res.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
