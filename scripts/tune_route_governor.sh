#!/usr/bin/env bash
# Stage 6's governor rule (docs/generalisation.md): route8 (the 4e candidate routed at 8 m) with the governor off,
# at 0.8 or at 1.2 m/s on stage 6's 210 tuning episodes; scripts/tuning_score.py names the winner.
#   bash scripts/tune_route_governor.sh OUT [WORKERS]     (OUT: tune_route.sh's folder, whose route8 it reuses)
set -euo pipefail
OUT=${1:?usage: tune_route_governor.sh OUT [WORKERS]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
[ -e "$OUT/tune/route8_coast/records.json" ] || { echo "run scripts/tune_route.sh $OUT first" >&2; exit 1; }
BASE=docs/training/khalasi_general_full/candidate_200k.pt
SHIELD=(--speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4 --route 8)
for g in 0.8 1.2; do $PY scripts/shield_policy.py "$BASE" "$OUT/route8_gov$g.pt" "${SHIELD[@]}" --governor "$g" >/dev/null; done
COAST=$($PY scripts/coast_worlds.py)
WAKES=$(for i in $(seq 1000000 1000011); do printf 'wake:%s ' "$i"; done)
fly() {   # who set evaluate-args...
  local who=$1 set=$2; shift 2
  [ -e "$OUT/tune/${who}_${set}/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$OUT/$who.pt" \
    "$@" --workers "$W" --out "$OUT/tune/${who}_${set}"
}
# shellcheck disable=SC2086  # COAST and WAKES are word lists
for who in route8_gov0.8 route8_gov1.2; do
  fly "$who" vertical --flows double_cylinder oscillating_cylinder single_cylinder --layouts vertical \
    --episodes 30 --seed 5000
  fly "$who" coast --flows $COAST --layouts random --episodes 3 --seed 9000
  fly "$who" wakes --flows $WAKES --layouts random --episodes 5 --seed 7000
done
$PY scripts/tuning_score.py "$OUT"/tune/route8*_vertical "$OUT"/tune/route8*_wakes "$OUT"/tune/route8*_coast \
  --against "$OUT/route8.pt" | tee "$OUT/governor_tuning.txt"
