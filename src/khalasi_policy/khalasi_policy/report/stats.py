"""Statistics of evaluation records (dicts from :func:`khalasi_policy.evaluation.evaluate_controller`), and text."""
from __future__ import annotations

import numpy as np


def select(records, controller, flow, layout, n=None):
    rs = [r for r in records if r["controller"] == controller and r["flow"] == flow and r["layout"] == layout]
    rs.sort(key=lambda r: r["episode_index"])
    return rs[:n] if n is not None else rs


def success_rate(rs):
    return float(np.mean([r["success"] for r in rs])) if rs else float("nan")


def energy_stats(rs, key="thrust_impulse"):
    e = [r[key] for r in rs if r["success"]]
    return (float(np.mean(e)), float(np.std(e)), len(e)) if e else (float("nan"), float("nan"), 0)


def pm(mean, std, digits=1):
    return "n/a" if not np.isfinite(mean) else f"{mean:.{digits}f} ± {std:.{digits}f}"


def pct(x):
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def efficiency(baseline, ours):
    ok = np.isfinite(baseline) and np.isfinite(ours) and baseline > 0
    return (baseline - ours) / baseline if ok else float("nan")


def grid_maps(records, flow_key):
    """(success (10,10), energy (10,10), counts) per grid point from grid-layout records."""
    succ = np.full((10, 10), np.nan)
    en = np.full((10, 10), np.nan)
    cnt = np.zeros((10, 10), dtype=int)
    by_point: dict = {}
    for r in records:
        by_point.setdefault(r["episode_index"] % 100, []).append(r)
    for p, rs in by_point.items():
        j, i = divmod(p, 10)
        valid = [r for r in rs if r.get("spawn_valid", True)]
        if not valid:
            continue
        cnt[j, i] = len(valid)
        succ[j, i] = success_rate(valid)
        e = [r["thrust_impulse"] for r in valid if r["success"]]
        en[j, i] = np.mean(e) if e else np.nan
    return succ, en, cnt


def fmt_change(c):
    return "–" if not np.isfinite(c) else f"{100 * c:.1f} %"


def ratio_to_bound(khalasi_recs, oracle_recs):
    """Mean of Khalasi's impulse / the oracle bound over the oracle's episodes Khalasi reached."""
    by_ep = {r["episode_index"]: r for r in khalasi_recs}
    rat = [by_ep[o["episode_index"]]["thrust_impulse"] / o["oracle_value"] for o in oracle_recs
           if o["episode_index"] in by_ep and by_ep[o["episode_index"]]["success"] and o["oracle_value"] > 0]
    return f"{np.mean(rat):.1f} x (n={len(rat)})" if rat else "n/a"
