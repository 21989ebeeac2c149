#!/usr/bin/env bash
# Stage 23 (docs/generalisation.md, its rule written before any of its episodes): stage 22's candidates (the shipped
# pace with its current limit at 0.45 or 0.6 m/s) screened on the family's cells worlds and on fresh plain and
# coastal worlds.  One phase per call; a phase whose output exists is not flown again.
#   bash docs/training/stage23/stage23.sh OUT screen   K: family:2950000:cells to 2950029:cells (random, 4 each,
#        seed 2950); M: the first 30 plain worlds from family:2960000 with a drawn peak of 0.45-0.80 m/s (random,
#        4 each, seed 2960); C: 40 coastal worlds from family:2970000 (random, 3 each, seed 2970)
#   bash docs/training/stage23/stage23.sh OUT tune|table1|grid|confirm NAME   stage 22's phases (its script)
set -euo pipefail
OUT=${1:?usage: stage23.sh OUT screen|tune|table1|grid|confirm [NAME]}
PHASE=${2:?usage: stage23.sh OUT screen|tune|table1|grid|confirm [NAME]}
cd "$(git rev-parse --show-toplevel)"
PY=${PY:-.venv/bin/python}
W=${WORKERS:-2}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
if [ "$PHASE" != screen ]; then
  exec bash docs/training/stage22/stage22.sh "$@"
fi
bash docs/training/stage22/stage22.sh "$OUT" build      # the candidates, as stage 22 builds them
D=docs/training/stage22
C45=$D/khalasi_pace0.9_pcl8_route_pc0.45.pt
C60=$D/khalasi_pace0.9_pcl8_route_pc0.6.pt
mkdir -p "$OUT"
CELLS=$(for s in $(seq 2950000 2950029); do printf 'family:%s:cells ' "$s"; done)
# chosen by the drawn peak alone (family.draw_params, no flow built, no episode flown)
MODERATE=$($PY scripts/coast_worlds.py --count 30 --first 2960000 --peak 0.45 0.80)
# shellcheck disable=SC2086  # word lists
[ -e "$OUT/screen_cells/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$C45" "$C60" \
  --flows $CELLS --layouts random --episodes 4 --seed 2950 --workers "$W" --out "$OUT/screen_cells"
# shellcheck disable=SC2086
[ -e "$OUT/screen_moderate/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$C45" "$C60" \
  --flows $MODERATE --layouts random --episodes 4 --seed 2960 --workers "$W" --out "$OUT/screen_moderate"
# shellcheck disable=SC2046
[ -e "$OUT/screen_coast/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$C45" "$C60" \
  --flows $($PY scripts/coast_worlds.py --count 40 --first 2970000) --layouts random --episodes 3 \
  --seed 2970 --workers "$W" --out "$OUT/screen_coast"
