#!/usr/bin/env bash
# Stage 19's screen (docs/generalisation.md), as run: E = the grid layout on the first four held-out wakes of
# wake:1000024-1000039 with an inflow of at least 0.4 m/s (held_out_wakes_*.txt, printed by
# `python -m khalasi_flow_sim.wake_family 1000024 1000040 --workers 2`, which also caches them), one episode per
# grid start, seed 2100; C = 40 fresh coastal family worlds, random layout, 3 episodes each, seed 2200.
#   bash docs/training/stage19/screen.sh OUT
set -euo pipefail
OUT=${1:?usage: screen.sh OUT}
cd "$(git rev-parse --show-toplevel)"
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
D=docs/training/stage19
WAKES=$($PY - "$D/held_out_wakes_1000024-1000039.txt" <<'P'
import re, sys
rows = [(m.group(1), float(m.group(2))) for m in (re.search(r"(wake:\d+):.*inflow ([\d.]+)", line)
                                                  for line in open(sys.argv[1])) if m]
strong = [w for w, v in rows if v >= 0.4][:4]
print(" ".join(strong if len(strong) == 4 else [w for w, _ in sorted(rows, key=lambda r: -r[1])[:4]]))
P
)
echo "E worlds: $WAKES"
CTL=(khalasi docs/training/khalasi_general_fresh_heavy/snapshot_630k.pt "$D/fh630k_on8_of.pt" "$D/fh630k_on12_of.pt")
# shellcheck disable=SC2086  # word lists
$PY -m khalasi_policy.evaluate --controllers "${CTL[@]}" --flows $WAKES --layouts grid --episodes 100 --seed 2100 \
  --workers 2 --out "$OUT/screen_edges"
# shellcheck disable=SC2046
$PY -m khalasi_policy.evaluate --controllers "${CTL[@]}" --flows $($PY scripts/coast_worlds.py --count 40 --first 2100000) \
  --layouts random --episodes 3 --seed 2200 --workers 2 --out "$OUT/screen_coast"
