#!/usr/bin/env bash
# Stage 22 (docs/generalisation.md, its rule written before any of its episodes): the shipped policy's pace in
# stronger currents (sac.shield_pace_current 0.45 or 0.6 m/s instead of 0.3).  One phase per call; a phase whose
# output exists is not flown again.
#   bash docs/training/stage22/stage22.sh OUT screen   M: the first 30 family worlds from family:2700000 with a drawn
#        peak of 0.45-0.80 m/s (random layout, 4 episodes each, seed 2600); C: 40 fresh coastal family worlds from
#        family:2600000 (random layout, 3 episodes each, seed 2600); the shipped policy and both candidates
#   bash docs/training/stage22/stage22.sh OUT tune NAME     stage 8's 274 tuning episodes, scored against stage 21's
#   bash docs/training/stage22/stage22.sh OUT table1 NAME   check (a): Table I's 100-episode vertical and L-shaped cells
#   bash docs/training/stage22/stage22.sh OUT grid NAME     check (a): Table I's grid, 500 episodes per flow at seed 0
#   bash docs/training/stage22/stage22.sh OUT confirm NAME  check (b): 30 fresh episodes per benchmark case, base 4150
#   bash docs/training/stage22/stage22.sh OUT build         the candidates only
set -euo pipefail
OUT=${1:?usage: stage22.sh OUT screen|tune|table1|grid|confirm [NAME]}
PHASE=${2:?usage: stage22.sh OUT screen|tune|table1|grid|confirm [NAME]}
NAME=${3:-}
cd "$(git rev-parse --show-toplevel)"
PY=${PY:-.venv/bin/python}
W=${WORKERS:-2}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
D=docs/training/stage22
# the shipped policy's own file and settings (stage 19's networks and map, stage 20's pace, stage 21's route length)
# with the pace's current limit raised
for c in 0.45 0.6; do
  f=$D/khalasi_pace0.9_pcl8_route_pc$c.pt
  [ -f "$f" ] || $PY scripts/shield_policy.py docs/training/stage19/fh630k_on12_of.pt "$f" --no-shield \
    --pace 0.9 --pace-clearance 8 --pace-route --pace-current $c
done
C45=$D/khalasi_pace0.9_pcl8_route_pc0.45.pt
C60=$D/khalasi_pace0.9_pcl8_route_pc0.6.pt
[ "$PHASE" = build ] && exit 0           # the candidates only (stage 23 screens them too)
if [ "$PHASE" != screen ]; then
  CAND=$D/$NAME.pt
  [ -n "$NAME" ] && [ -f "$CAND" ] || { echo "stage22: $PHASE needs a candidate NAME (a file $D/NAME.pt)" >&2; exit 2; }
fi
mkdir -p "$OUT"
case $PHASE in
  screen)
    # chosen by the drawn peak alone (family.draw_params, no flow built, no episode flown)
    MODERATE=$($PY scripts/coast_worlds.py --count 30 --first 2700000 --peak 0.45 0.80)
    # shellcheck disable=SC2086  # word lists
    [ -e "$OUT/screen_moderate/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$C45" \
      "$C60" --flows $MODERATE --layouts random --episodes 4 --seed 2600 --workers "$W" --out "$OUT/screen_moderate"
    # shellcheck disable=SC2046
    [ -e "$OUT/screen_coast/records.json" ] || $PY -m khalasi_policy.evaluate --controllers khalasi "$C45" "$C60" \
      --flows $($PY scripts/coast_worlds.py --count 40 --first 2600000) --layouts random --episodes 3 \
      --seed 2600 --workers "$W" --out "$OUT/screen_coast" ;;
  tune)
    # the incumbent: the shipped policy's stage 21 records, under the name they were flown as
    source scripts/tuning_sets.sh
    score_stage8 "$OUT" "$NAME" "$CAND" docs/training/stage21/tune/khalasi_pace0.9_pcl8_route \
      runs/s24/stage21/khalasi_pace0.9_pcl8_route.pt "$OUT/stage22_tuning_$NAME.txt" "$W" ;;
  table1) source scripts/tuning_sets.sh; fly_table1 "$OUT" "$CAND" "$W" ;;
  grid) source scripts/tuning_sets.sh; fly_grid "$OUT" "$CAND" "$W" ;;
  confirm) source scripts/tuning_sets.sh; fly_confirm "$OUT" "$CAND" 4150 "$W" ;;
  *) echo "stage22: no phase '$PHASE'" >&2; exit 2 ;;
esac
