"""Plot a training run's curves (progress.csv + eval.csv) into one PNG.

    python scripts/plot_training.py runs/khalasi [runs/naive ...] --out docs/figures/training.png

A run given as ``FOLDER:OFFSET`` is drawn shifted by OFFSET env steps, so the
stages of a chained run (``train.init_from``) line up on one axis, e.g.
``docs/training/khalasi_stage1 docs/training/khalasi_stage2:420000 docs/training/khalasi:720000``.
"""
import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan for r in rows]) for k in rows[0]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", help="run folders, each optionally FOLDER:OFFSET (env steps)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    for spec in args.runs:
        folder, _, off = spec.rpartition(":")
        run, offset = (Path(folder), int(off)) if off.isdigit() else (Path(spec), 0)
        name = run.name
        prog = read(run / "progress.csv")
        if prog:
            prog["env_steps"] = prog["env_steps"] + offset
            ax[0].plot(prog["env_steps"], prog["success"], label=f"{name} (training episodes)", alpha=0.6)
            ax[2].plot(prog["env_steps"], prog["return"], label=name, alpha=0.8)
        if (run / "eval.csv").exists():
            with open(run / "eval.csv") as f:
                rows = list(csv.DictReader(f))
            steps = sorted({int(r["env_steps"]) for r in rows})
            succ = [np.mean([float(r["success"]) for r in rows if int(r["env_steps"]) == s]) for s in steps]
            en = [np.nanmean([float(r["thrust_impulse_mean"]) for r in rows if int(r["env_steps"]) == s])
                  for s in steps]
            steps = [s + offset for s in steps]
            ax[0].plot(steps, succ, "o-", label=f"{name} (evaluation, 3 flows)")
            ax[1].plot(steps, en, "o-", label=name)
    ax[0].set(xlabel="env steps", ylabel="success rate", title="success (vertical spawn)", ylim=(0, 1.02))
    ax[1].set(xlabel="env steps", ylabel="thrust impulse of successes [N s]", title="energy (evaluation)")
    ax[2].set(xlabel="env steps", ylabel="episode return", title="training return (last 50 episodes)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
