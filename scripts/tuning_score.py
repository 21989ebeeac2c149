"""Score controllers on the generalist's 150 tuning episodes (docs/generalisation.md, stage 4d's rule).

    python scripts/tuning_score.py runs/s10/tune_vertical runs/s10/tune_wakes [--against NAME]

Each folder holds an ``evaluate`` CLI ``records.json`` (the 90 vertical episodes at seed 5000, the 60 on the
held-out wakes at seed 7000).  Per controller: episodes reached of all, the mean thrust impulse over the reached
episodes (episode-weighted over all folders, as every stage's comparison has been written) and per folder.  The
rule: the highest count reached wins, ties to the lower mean impulse; ``--against`` names the incumbent, which
keeps the place on a full tie.  ``--cap SET=RATIO`` (stage 8's rule) puts out of the running every controller
whose mean impulse over the reached episodes of its folders named ``*SET`` is above RATIO times the incumbent's there;
``--cap-per-flow SET=RATIO`` (stage 8b's) does so per flow, on the mean of per-episode ratios to the incumbent
(episodes paired by flow and seed, both reached).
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


def set_impulse(s: dict, suffix: str) -> float:
    """Mean impulse over the reached episodes of a controller's folders whose name ends with ``suffix``."""
    parts = [(k, imp) for f, k, _, imp in s["parts"] if f.endswith(suffix) and k]
    return sum(k * imp for k, imp in parts) / sum(k for k, _ in parts) if parts else float("nan")


def over_cap(scores: dict[str, dict], incumbent: str, suffix: str, ratio: float) -> dict[str, float]:
    """Controllers whose impulse on the ``suffix`` folders is above ``ratio`` x the incumbent's: name -> their ratio."""
    base = set_impulse(scores[incumbent], suffix)
    ratios = {name: set_impulse(s, suffix) / base for name, s in scores.items()}
    return {name: r for name, r in ratios.items() if name != incumbent and not r <= ratio}


def flow_ratios(folders: list[Path], incumbent: str, suffix: str) -> dict[str, dict[str, float]]:
    """controller -> {flow: mean per-episode impulse ratio to the incumbent} over the ``suffix`` folders' episodes
    (paired by flow and seed, both reached)."""
    recs = [r for f in folders if f.name.endswith(suffix) for r in load(f)]
    base = {(r["flow"], r["seed"]): r for r in recs if r["controller"] == incumbent and r["success"]}
    pairs: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in recs:
        b = base.get((r["flow"], r["seed"]))
        if r["controller"] != incumbent and r["success"] and b is not None:
            pairs[r["controller"]][r["flow"]].append(r["thrust_impulse"] / b["thrust_impulse"])
    return {c: {fl: sum(v) / len(v) for fl, v in per.items()} for c, per in pairs.items()}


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
    ap.add_argument("--cap", default=None, metavar="SET=RATIO",
                    help="out: a controller above RATIO x the incumbent's impulse on the folders named *SET")
    ap.add_argument("--cap-per-flow", default=None, metavar="SET=RATIO",
                    help="out: a controller above RATIO x the incumbent's impulse on any one flow of the *SET folders "
                         "(mean of per-episode ratios)")
    a = ap.parse_args(argv)
    scores = score(a.folders)
    if not scores:
        print("tuning_score: no records", file=sys.stderr)
        return 1
    if a.against is not None and a.against not in scores:
        print(f"tuning_score: --against {a.against!r} is not among {sorted(scores)}", file=sys.stderr)
        return 1
    out: dict[str, str] = {}
    for flag, spec in (("--cap", a.cap), ("--cap-per-flow", a.cap_per_flow)):
        if spec is None:
            continue
        suffix, _, ratio = spec.partition("=")
        try:
            cap = float(ratio)
        except ValueError:
            cap = float("nan")
        if a.against is None or not suffix or not cap > 0:
            print(f"tuning_score: {flag} {spec!r} needs the form SET=RATIO (RATIO > 0) and --against",
                  file=sys.stderr)
            return 1
        if flag == "--cap":
            for name, r in over_cap(scores, a.against, suffix, cap).items():
                out.setdefault(name, f"{r:.3f}x the incumbent's impulse on *{suffix}")
        else:
            for name, per in flow_ratios(a.folders, a.against, suffix).items():
                worst = max(per, key=per.get)
                if not per[worst] <= cap:
                    out.setdefault(name, f"{per[worst]:.3f}x the incumbent's impulse on {worst} in *{suffix}")
    for name, s in sorted(scores.items(), key=lambda kv: kv[0]):
        parts = " / ".join(f"{f}: {k} of {n} at {imp:.0f}" for f, k, n, imp in s["parts"])
        cut = f" [out: {out[name]}]" if name in out else ""
        print(f"{name}: {s['reached']} of {s['episodes']} at {s['impulse']:.0f} N s ({parts}){cut}")
    print(f"winner: {winner({n: s for n, s in scores.items() if n not in out}, a.against)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
