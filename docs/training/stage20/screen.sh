#!/usr/bin/env bash
# Stage 20's screen (docs/generalisation.md), as run: W = vertical layout on the first four held-out wakes of
# wake:1000012-1000016 and wake:1000024-1000039 (in that order) with an inflow of at most 0.26 m/s, 25 episodes
# each, seed 2300; C = 40 fresh coastal family worlds, random layout, 3 episodes each, seed 2400. The candidates
# are the shipped policy's file plus the pace (built here by scripts/shield_policy.py).
#   bash docs/training/stage20/screen.sh OUT
set -euo pipefail
OUT=${1:?usage: screen.sh OUT}
cd "$(git rev-parse --show-toplevel)"
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
D=docs/training/stage20
for f in 0.8 0.9; do
  [ -f "$D/khalasi_pace${f}_pcl8.pt" ] || $PY scripts/shield_policy.py docs/training/stage19/fh630k_on12_of.pt \
    "$D/khalasi_pace${f}_pcl8.pt" --no-shield --pace "$f" --pace-clearance 8
done
WAKES=$($PY - <<'P'
from khalasi_flow_sim import make_flow
seeds = list(range(1000012, 1000017)) + list(range(1000024, 1000040))
weak = []
for s in seeds:
    v = make_flow(f"wake:{s}").cfg.inflow_speed
    if v <= 0.26:
        weak.append(f"wake:{s}")
        print(f"wake:{s} inflow {v:.3f} m/s", file=__import__("sys").stderr)
    if len(weak) == 4:
        break
print(" ".join(weak))
P
)
echo "W worlds: $WAKES"
CTL=(khalasi "$D/khalasi_pace0.8_pcl8.pt" "$D/khalasi_pace0.9_pcl8.pt")
# shellcheck disable=SC2086  # word lists
$PY -m khalasi_policy.evaluate --controllers "${CTL[@]}" --flows $WAKES --layouts vertical --episodes 25 --seed 2300 \
  --workers 2 --out "$OUT/screen_weak"
# shellcheck disable=SC2046
$PY -m khalasi_policy.evaluate --controllers "${CTL[@]}" --flows $($PY scripts/coast_worlds.py --count 40 --first 2300000) \
  --layouts random --episodes 3 --seed 2400 --workers 2 --out "$OUT/screen_coast"
