"""Plot tuning results: episodes reached and mean impulse per controller and tuning set (scripts/tuning_score.py's).

    python scripts/plot_tuning.py runs/stage8/tune/*_{vertical,wakes,coast,upstream} --out docs/figures/stage8.png

A tuning set is the part of a folder's name after the controller's (``deadline0.8_upstream`` -> ``upstream``);
controllers are named by their file's stem, in the order first met.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tuning_score import score


def table(folders: list[Path]) -> tuple[list[str], list[str], dict]:
    """(controllers, sets, {(controller, set): (reached, episodes, impulse)}) from the folders' records."""
    cells, ctls, sets = {}, [], []
    for name, s in score(folders).items():
        ctl = Path(name).stem
        for folder, k, n, imp in s["parts"]:
            tset = folder[len(ctl) + 1:] if folder.startswith(ctl + "_") else folder
            cells[(ctl, tset)] = (k, n, imp)
            ctls += [ctl] if ctl not in ctls else []
            sets += [tset] if tset not in sets else []
    return ctls, sets, cells


def plot(folders: list[Path], out: Path, title: str = "") -> None:
    ctls, sets, cells = table(folders)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(ctls)
    x = np.arange(len(sets))
    for j, ctl in enumerate(ctls):
        frac = [cells[(ctl, s)][0] / cells[(ctl, s)][1] if (ctl, s) in cells else np.nan for s in sets]
        imp = [cells[(ctl, s)][2] if (ctl, s) in cells else np.nan for s in sets]
        ax1.bar(x + j * width, np.array(frac) * 100, width, label=ctl)
        ax2.bar(x + j * width, imp, width, label=ctl)
    for ax, label in ((ax1, "episodes reached (%)"), (ax2, "mean thrust impulse, reached (N s)")):
        ax.set_xticks(x + 0.4 - width / 2, sets)
        ax.set_ylabel(label)
    ax1.set_ylim(50, 101)
    ax1.legend(fontsize=7, loc="lower left")
    fig.suptitle(title or "tuning episodes")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--title", default="")
    a = ap.parse_args(argv)
    try:
        plot(a.folders, a.out, a.title)
    except SystemExit as e:          # tuning_score's one-line error for a folder without records
        print(e, file=sys.stderr)
        return 1
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
