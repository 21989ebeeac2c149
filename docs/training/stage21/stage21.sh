#!/usr/bin/env bash
# Stage 21 (docs/generalisation.md, its rule written before any of its episodes): the shipped policy's pace on the
# chart route's remaining length.  One phase per call; a phase whose output exists is not flown again.
#   bash docs/training/stage21/stage21.sh OUT screen   W: the next four held-out wakes with an inflow of at most
#        0.26 m/s after stage 20's (vertical, 25 episodes each, seed 2500); C: 40 fresh coastal family worlds
#        (random layout, 3 episodes each, seed 2500); the shipped policy and the candidate
#   bash docs/training/stage21/stage21.sh OUT tune     stage 8's 274 tuning episodes, scored against stage 20's
#   bash docs/training/stage21/stage21.sh OUT table1   check (a): Table I's 100-episode vertical and L-shaped cells
#   bash docs/training/stage21/stage21.sh OUT grid     check (a): Table I's grid, 500 episodes per flow at seed 0
#   bash docs/training/stage21/stage21.sh OUT confirm  check (b): 30 fresh episodes per benchmark case, base 4050
set -euo pipefail
OUT=${1:?usage: stage21.sh OUT screen|tune|table1|grid|confirm}
PHASE=${2:?usage: stage21.sh OUT screen|tune|table1|grid|confirm}
cd "$(git rev-parse --show-toplevel)"
PY=${PY:-.venv/bin/python}
W=${WORKERS:-2}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
D=docs/training/stage21
CAND=$D/khalasi_pace0.9_pcl8_route.pt
# the shipped policy's own file and settings (stage 19's networks and map, stage 20's pace), plus the route length
[ -f "$CAND" ] || $PY scripts/shield_policy.py docs/training/stage19/fh630k_on12_of.pt "$CAND" --no-shield \
  --pace 0.9 --pace-clearance 8 --pace-route
mkdir -p "$OUT"
case $PHASE in
  screen)
    WAKES="wake:1000029 wake:1000031 wake:1000033 wake:1000034"   # inflow 0.147 / 0.184 / 0.156 / 0.088 m/s
    # shellcheck disable=SC2086  # word lists
    [ -e "$OUT/screen_weak/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$CAND" \
      --flows $WAKES --layouts vertical --episodes 25 --seed 2500 --workers "$W" --out "$OUT/screen_weak"
    # shellcheck disable=SC2046
    [ -e "$OUT/screen_coast/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$CAND" \
      --flows $($PY scripts/coast_worlds.py --count 40 --first 2500000) --layouts random --episodes 3 \
      --seed 2500 --workers "$W" --out "$OUT/screen_coast" ;;
  tune)
    source scripts/tuning_sets.sh
    score_stage8 "$OUT" khalasi_pace0.9_pcl8_route "$CAND" docs/training/stage20/tune/khalasi_pace0.9_pcl8 \
      runs/s22/tune20/khalasi_pace0.9_pcl8.pt "$OUT/stage21_tuning.txt" "$W" ;;
  table1) source scripts/tuning_sets.sh; fly_table1 "$OUT" "$CAND" "$W" ;;
  grid) source scripts/tuning_sets.sh; fly_grid "$OUT" "$CAND" "$W" ;;
  confirm) source scripts/tuning_sets.sh; fly_confirm "$OUT" "$CAND" 4050 "$W" ;;
  *) echo "stage21: no phase '$PHASE'" >&2; exit 2 ;;
esac
