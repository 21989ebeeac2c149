"""Pick the generalist candidate by the rule fixed before the runs (docs/generalisation.md).

    python scripts/select_generalist.py runs/khalasi_general runs/khalasi_general_scratch [--plot F.png]

Each run's ``eval.csv`` holds, per evaluation, the success on 10 vertical episodes per wake and on one episode in
each of its held-out worlds (rows ``family``, ``calm``, ``wake``: see GROUPS); a snapshot's key is the success
over all those episodes together, ties to the lower mean impulse (episode-weighted over the rows that reached).
Prints every snapshot's key and the candidate's ``snapshots/policy_XXXXXXXX.pt``.

``--screen K`` applies stage 18's screen instead (per run): of the evaluations at ``--from`` env steps or later
whose success is at least the run's best minus ``--slack`` episodes, the K with the lowest mean impulse (ties to
the later); those go on to the tuning episodes, which decide.  ``--exclude STEPS`` (repeatable) takes evaluations
already flown out of the pick after a run goes on; they still count towards the run's best success.
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path
from typing import Iterable

import numpy as np
import yaml

#: Evaluation rows that are held-out world groups (one episode per world) and the config key of their count.
GROUPS = {"family": "eval_worlds", "calm": "eval_calm", "wake": "eval_wakes", "cells": "eval_cells"}


def episodes_per_row(run: Path) -> dict:
    cfg_file = run / "config.yaml" if (run / "config.yaml").exists() else run / "config_as_run.yaml"
    cfg = yaml.safe_load(cfg_file.read_text())
    per_flow = int(cfg["train"]["eval_episodes_per_flow"])
    fam = cfg.get("family") or {}
    return defaultdict(lambda: per_flow, {g: int(fam.get(k, 0)) for g, k in GROUPS.items()})


def evaluations(run: Path) -> dict[int, list[dict]]:
    """The run's ``eval.csv`` rows grouped by the env steps of their evaluation."""
    rows = defaultdict(list)
    with open(run / "eval.csv") as f:
        for r in csv.DictReader(f):
            rows[int(r["env_steps"])].append(r)
    return rows


def episodes_in(run: Path, rows: list[dict]) -> int:
    """How many episodes one evaluation's rows stand for (a held-out group's row counts its worlds)."""
    n = episodes_per_row(run)
    return sum(n[r["flow"]] for r in rows)


def keys(run: Path) -> list[tuple]:
    n = episodes_per_row(run)
    out = []
    for steps, rs in sorted(evaluations(run).items()):
        eps = episodes_in(run, rs)
        succ = sum(float(r["success"]) * n[r["flow"]] for r in rs) / eps
        reached = [(float(r["thrust_impulse_mean"]), float(r["success"]) * n[r["flow"]]) for r in rs
                   if float(r["success"]) > 0]
        imp = sum(i * w for i, w in reached) / max(sum(w for _, w in reached), 1e-9)
        out.append((round(succ, 6), -imp, steps, run))
    return out


def screen(run: Path, k: int, from_steps: int, slack: int, exclude: Iterable[int] = ()) -> list[tuple]:
    """Stage 18's screen on one run: the ``k`` lowest-impulse evaluations near the run's best success.

    "Near" is at most ``slack`` episodes below the best success over the evaluations at ``from_steps`` or later
    (the success key counts every evaluation episode once, so ``slack / episodes`` of it).  Evaluations in
    ``exclude`` (flown already) set the best but are not picked."""
    late = [key for key in keys(run) if key[2] >= from_steps]
    if not late:
        return []
    per_eval = {steps: episodes_in(run, rs) for steps, rs in evaluations(run).items()}
    best = max(key[0] for key in late)
    # each evaluation's own episode count: an evaluation short of a group is judged on the episodes it had
    flown = set(exclude)
    near = [key for key in late if key[0] >= best - slack / per_eval[key[2]] - 1e-9 and key[2] not in flown]
    return sorted(near, key=lambda key: (-key[1], -key[2]))[:k]


def plot(runs: list[Path], path: Path) -> None:
    """Evaluation success against env steps per run: the wakes (vertical) and the held-out worlds."""
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for run in runs:
        rows = defaultdict(dict)
        with open(run / "eval.csv") as f:
            for r in csv.DictReader(f):
                rows[r["flow"]][int(r["env_steps"])] = float(r["success"])
        wakes = [k for k in rows if k not in GROUPS]
        steps = sorted(rows[wakes[0]])
        (line,) = axs[0].plot(steps, [np.mean([rows[w][s] for w in wakes]) for s in steps], marker="o",
                              label=run.name)
        color = line.get_color()            # one colour per run in every panel; calm worlds dashed
        if "family" in rows:
            axs[1].plot(steps, [rows["family"][s] for s in steps], marker="o", color=color, label=run.name)
        if "calm" in rows:
            axs[1].plot(steps, [rows["calm"][s] for s in steps], marker="x", ls="--", color=color,
                        label=f"{run.name} (calm)")
        if "wake" in rows:
            axs[1].plot(steps, [rows["wake"][s] for s in steps], marker="s", ls=":", color=color,
                        label=f"{run.name} (wakes)")
        axs[2].plot([k[2] for k in keys(run)], [k[0] for k in keys(run)], marker="o", color=color, label=run.name)
    for ax, title in zip(axs, ("three wakes, vertical (30 episodes)", "held-out worlds (calm dashed, wakes dotted)",
                               "selection key (all episodes)")):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v / 1e3:.0f}k"))
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("success")
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="training run folders (eval.csv and config.yaml or "
                                                        "config_as_run.yaml)")
    ap.add_argument("--plot", type=Path, help="write the evaluations against env steps to this image")
    ap.add_argument("--screen", type=int, metavar="K",
                    help="stage 18's screen: per run the K lowest-impulse evaluations near its best success")
    ap.add_argument("--from", dest="from_steps", type=int, default=120000,
                    help="with --screen: only evaluations at this many env steps or later (default 120000)")
    ap.add_argument("--slack", type=int, default=2,
                    help="with --screen: episodes below the run's best success still screened (default 2)")
    ap.add_argument("--exclude", type=int, action="append", default=[], metavar="STEPS",
                    help="with --screen: an evaluation (env steps) already flown, not picked again (repeatable)")
    args = ap.parse_args(argv)
    for run in args.runs:
        if not (run / "eval.csv").is_file() or not any((run / f).is_file()
                                                        for f in ("config.yaml", "config_as_run.yaml")):
            ap.error(f"{run}: not a training run folder (needs eval.csv and config.yaml or config_as_run.yaml)")
    runs = args.runs
    if args.plot is not None:
        plot(runs, args.plot)
    allk = []
    for run in runs:
        for succ, nimp, steps, _ in keys(run):
            snap = run / "snapshots" / f"policy_{steps:08d}.pt"
            note = "" if snap.exists() else "(no snapshot)"
            print(f"{run.name:28s} {steps:8d}  success {succ:.3f}  impulse {-nimp:7.1f}  {note}")
            allk.append((succ, nimp, steps, run, snap.exists()))
    if not allk:
        ap.error("no evaluations in " + ", ".join(str(r) for r in runs))
    if args.screen is not None:
        for run in runs:
            picked = screen(run, args.screen, args.from_steps, args.slack, args.exclude)
            if not picked:
                print(f"screened: {run.name}: no evaluation at {args.from_steps} env steps or later")
            for succ, nimp, steps, _ in picked:
                print(f"screened: {run.name} at {steps} env steps (success {succ:.3f}, impulse {-nimp:.1f}): "
                      f"{run / 'snapshots' / f'policy_{steps:08d}.pt'}")
        return 0
    # pick among the snapshots kept (a run folder copied without its snapshots: among all evaluations)
    kept = [k for k in allk if k[4]] or allk
    best = max(kept, key=lambda k: (k[0], k[1]))
    print(f"candidate: {best[3].name} at {best[2]} env steps (success {best[0]:.3f}, impulse {-best[1]:.1f}): "
          f"{best[3] / 'snapshots' / f'policy_{best[2]:08d}.pt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
