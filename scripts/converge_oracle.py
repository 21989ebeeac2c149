"""Refine the oracle's convergence tables further than ``make paper`` does, resumably.

    .venv/bin/python scripts/converge_oracle.py [--records results/oracle_records.json]
        [--flows double_cylinder oscillating_cylinder] [--max-seconds 4000] [--state runs/converge_oracle]

``scripts/paper.py --oracle-only`` stops refining an episode's cell when the
next level's predicted cost passes its cap (900 s at full scale).  This script
goes on from the rows already in ``oracle_records.json`` (episode 0 of each
flow, the same start, goal and start phase), one process per flow, with a
larger cap per level.  Every finished level is saved to
``--state``/FLOW_SCHEME.json at once, and the level being solved checkpoints
its sweep to FLOW_SCHEME.solve.pt every 10 minutes, so an interrupted run
resumes from its last level and inside it; when all flows are done, their rows replace the flow's table in
the records file (``oracle_convergence``, or ``oracle_convergence_<scheme>``
for ``--interpolation`` other than bicubic; each new row notes the cap and
tolerance it ran under), and

    .venv/bin/python scripts/paper.py --oracle-only --reuse-oracle

re-renders ``results/oracle.md`` from them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def _converge(flow_name: str, episode: dict, rows: list, max_seconds: float, state: Path, levels: int,
              interpolation: str, tol: float, scheme: str = "direct", threads: int = 1) -> list:
    import numba
    import torch

    from khalasi_policy.oracle import OracleConfig, converge_oracle
    from khalasi_policy.env import EnvConfig
    from khalasi_policy.evaluate import load_flow

    torch.set_num_threads(1)                   # one core per flow for the direct scheme's torch passes
    numba.set_num_threads(threads)             # the split scheme's kernels share the cores among the flows
    flow = load_flow(flow_name)
    horizon = EnvConfig().max_steps * EnvConfig().dt

    n_before = len(rows)

    def save(rs):
        for r in rs[n_before:]:                # the levels this run solved
            r.setdefault("cap_s", max_seconds)
            r.setdefault("interpolation", interpolation)
            r.setdefault("scheme", scheme)
            r.setdefault("tol", tol)
        state.write_text(json.dumps(rs, indent=1, default=float))
        print(f"{flow_name}: level {len(rs) - 1} saved ({rs[-1]['value_Ns']:.1f} N s at {rs[-1]['cell_m']:g} m)",
              flush=True)

    start_cfg = OracleConfig(cell=5.0, time_step=0.5, interpolation=interpolation, scheme=scheme)  # paper.py's start
    out, _ = converge_oracle(flow, episode["start"], episode["goal"], episode["t0"], horizon, start_cfg,
                             max_seconds=max_seconds, max_levels=levels, tol=tol, progress=True, resume=rows,
                             on_row=save, keep_history=False, checkpoint=state.with_suffix(".solve.pt"))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--records", type=Path, default=Path("results/oracle_records.json"))
    ap.add_argument("--flows", nargs="+", default=None, help="default: every flow in the records")
    ap.add_argument("--max-seconds", type=float, default=4000.0, help="cap on a level's predicted solve seconds")
    ap.add_argument("--tol", type=float, default=0.02,
                    help="relative change that counts as converged (default 0.02; stricter refines a converged table)")
    ap.add_argument("--levels", type=int, default=7, help="at most this many rows per table")
    ap.add_argument("--state", type=Path, default=Path("runs/converge_oracle"))
    ap.add_argument("--interpolation", choices=("bicubic", "monotone", "bilinear"), default="bicubic",
                    help="the DP's scheme (default bicubic, the records' own tables); another one keeps its "
                         "tables under oracle_convergence_<scheme>, which paper.py renders as a cross-check")
    ap.add_argument("--scheme", choices=("direct", "split"), default="direct",
                    help="the DP's update (default direct, the records' own tables); split (with monotone or "
                         "bilinear) is ~6x faster at 0.625 m (before its numba kernels) and keeps its tables under "
                         "oracle_convergence_<interpolation>_split")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: one per flow)")
    ap.add_argument("--out", type=Path, default=None, help="write the tables there (default: --records itself)")
    a = ap.parse_args(argv)
    try:
        blob = json.loads(a.records.read_text())
        oracle = blob["oracle"]
        if a.scheme == "split" and a.interpolation == "bicubic":
            ap.error("--scheme split needs --interpolation monotone or bilinear")
        label = a.interpolation + ("_split" if a.scheme == "split" else "")
        key = "oracle_convergence" + ("" if label == "bicubic" else f"_{label}")
        conv = blob.get(key, {})
    except (OSError, ValueError, KeyError) as e:
        print(f"{a.records}: not an oracle_records.json of scripts/paper.py --oracle-only ({e})", file=sys.stderr)
        return 1
    flows = a.flows or list(oracle)
    missing = [f for f in flows if f not in oracle or not oracle[f]]
    if missing:
        print(f"{a.records} has no oracle episode for {missing}", file=sys.stderr)
        return 1
    a.state.mkdir(parents=True, exist_ok=True)
    jobs = {}
    with ProcessPoolExecutor(max_workers=a.workers or len(flows)) as pool:
        for f in flows:
            state = a.state / f"{f}_{label}.json"
            rows = conv.get(f, [])
            if state.exists():
                saved = json.loads(state.read_text())
                rows = saved if len(saved) >= len(rows) else rows
            ep = {k: oracle[f][0][k] for k in ("start", "goal", "t0")}
            jobs[f] = pool.submit(_converge, f, ep, rows, a.max_seconds, state, a.levels, a.interpolation, a.tol,
                                  a.scheme, max(1, (os.cpu_count() or 1) // (a.workers or len(flows))))
        results = {f: j.result() for f, j in jobs.items()}
    out = a.out or a.records
    blob = json.loads((out if out.exists() else a.records).read_text())   # re-read: it may have changed meanwhile
    blob.setdefault(key, {}).update(results)
    out.write_text(json.dumps(blob, default=float))
    for f, rows in results.items():
        last = rows[-1]
        print(f"{f}: {'converged' if last['converged'] else 'not converged'} at {last['cell_m']:g} m, "
              f"{last['value_Ns']:.1f} N s (change {last['change']:.1%})")
    print(f"wrote {out}; re-render with: scripts/paper.py --oracle-only --reuse-oracle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
