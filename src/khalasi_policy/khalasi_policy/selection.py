"""Choose among trained policies on held-out episodes, against A* on the same episodes.

The target (vertical spawn, per flow): success >= 90 % and a mean thrust
impulse of the successful episodes below A*'s.  The reported figure uses seed
0 episodes 0-19 and training evaluates on seeds 10_000+, so selection runs on
the disjoint seed 0 episodes 20-49 by default (episode i of seed s has seed
s + i).  Among the candidates that meet the target the lowest mean energy
ratio to A* wins; when none does, the highest worst-flow success, then the
lowest ratio.  ``scripts/select_policy.py`` (one set of snapshots) and
``python -m khalasi_policy.sweep`` (every run of a sweep) both choose with it.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .evaluate import run_jobs

FLOWS = ("single_cylinder", "double_cylinder", "oscillating_cylinder")
SELECTION_SEED, SELECTION_FIRST, SELECTION_EPISODES = 0, 20, 30


def by_flow(records, controller):
    """{flow: {episode_index: record}} of one controller's records."""
    out = {}
    for r in records:
        if r["controller"] == controller:
            out.setdefault(r["flow"], {})[r["episode_index"]] = r
    return out


def compare(cand: dict, astar: dict, flows=FLOWS) -> dict:
    """Per flow: success, mean energy of successes, A*'s, paired energies; and whether the target holds."""
    rows, ok = {}, True
    for flow in flows:
        c, a = cand[flow], astar[flow]
        succ = float(np.mean([r["success"] for r in c.values()]))
        e_c = [r["thrust_impulse"] for r in c.values() if r["success"]]
        e_a = [r["thrust_impulse"] for r in a.values() if r["success"]]
        both = [i for i in c if c[i]["success"] and a.get(i, {}).get("success")]
        row = {"success": succ, "energy": float(np.mean(e_c)) if e_c else float("nan"),
               "astar_success": float(np.mean([r["success"] for r in a.values()])),
               "astar_energy": float(np.mean(e_a)) if e_a else float("nan"),
               "paired_n": len(both),
               "paired_energy": float(np.mean([c[i]["thrust_impulse"] for i in both])) if both else float("nan"),
               "paired_astar": float(np.mean([a[i]["thrust_impulse"] for i in both])) if both else float("nan")}
        row["meets"] = bool(succ >= 0.9 and row["energy"] < row["astar_energy"])
        ok &= row["meets"]
        rows[flow] = row
    return {"flows": rows, "meets_target": bool(ok),
            "min_success": min(r["success"] for r in rows.values()),
            "success": float(np.mean([r["success"] for r in rows.values()])),
            "energy": _mean_finite([r["energy"] for r in rows.values()]),
            "energy_ratio": float(np.mean([r["energy"] / r["astar_energy"] for r in rows.values()]))}


def _mean_finite(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else float("nan")


def pick(results: dict) -> str:
    """The chosen candidate of ``{name: compare(...)}`` (see module docstring)."""
    met = [p for p, r in results.items() if r["meets_target"]]
    if met:
        return min(met, key=lambda p: results[p]["energy_ratio"])

    def key(p):
        ratio = results[p]["energy_ratio"]
        return results[p]["min_success"], -ratio if np.isfinite(ratio) else -np.inf
    return max(results, key=key)


def astar_from_records(path: Path, seed: int, episodes: range, flows=FLOWS) -> list:
    """A*'s vertical records of ``episodes`` in a records JSON (the paper run's), or [] when it lacks any."""
    if not Path(path).exists():
        return []
    blob = json.loads(Path(path).read_text())
    if blob.get("seed") != seed:
        return []
    recs = [r for r in blob["records"] if r["controller"] == "astar" and r["layout"] == "vertical"
            and r["flow"] in flows and r["episode_index"] in episodes]
    return recs if len(recs) == len(flows) * len(episodes) else []


def select(policies, seed: int = SELECTION_SEED, first_episode: int = SELECTION_FIRST,
           episodes: int = SELECTION_EPISODES, flows=FLOWS, workers: int = 2, astar_records: Path | None = None,
           max_steps: int | None = None, backend: str = "local", address: str | None = None,
           chunk: int = 10) -> dict:
    """Evaluate ``policies`` (paths or shipped names) and A* on the held-out episodes; compare; pick.

    Returns ``{"results": {policy: compare(...)}, "best": policy, "records": [...], "astar_from": str}``.
    A*'s records come from ``astar_records`` when it holds all of them (and
    ``max_steps`` is the default), else they are evaluated.
    """
    want = range(first_episode, first_episode + episodes)
    flows = tuple(flows)
    astar_recs = astar_from_records(astar_records, seed, want, flows) if astar_records and max_steps is None else []
    astar_from = str(astar_records) if astar_recs else "evaluated"
    run = dict(seed=seed, workers=workers, first_episode=first_episode, max_steps=max_steps, backend=backend,
               address=address, chunk=chunk)
    if not astar_recs:
        astar_recs, _ = run_jobs([("astar", f, "vertical") for f in flows], episodes, desc="astar", **run)
    records, _ = run_jobs([(str(p), f, "vertical") for p in policies for f in flows], episodes, desc="select",
                          **run)
    records = astar_recs + records
    astar = by_flow(records, "astar")
    results = {str(p): compare(by_flow(records, str(p)), astar, flows) for p in policies}
    return {"seed": seed, "episodes": list(want), "flows": list(flows), "results": results,
            "best": pick(results), "astar_from": astar_from,
            "records": [{k: v for k, v in r.items() if k != "trajectory"} for r in records]}
