#!/usr/bin/env bash
# The shipped policy routed (docs/generalisation.md, stage 6): khalasi as shipped against khalasi with the chart
# route at 8 m (no shield) on stage 6's 210 tuning episodes; scripts/tuning_score.py names the winner.
#   bash scripts/tune_route_shipped.sh OUT [WORKERS]     (resumable; OUT may be tune_route.sh's folder)
set -euo pipefail
OUT=${1:?usage: tune_route_shipped.sh OUT [WORKERS]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$OUT/tune"
[ -e "$OUT/khalasi_asis.pt" ] || cp src/khalasi_policy/khalasi_policy/policies/khalasi.pt "$OUT/khalasi_asis.pt"
$PY scripts/shield_policy.py khalasi "$OUT/khalasi_route8.pt" --no-shield --route 8 >/dev/null
COAST=$($PY scripts/coast_worlds.py)
WAKES=$(for i in $(seq 1000000 1000011); do printf 'wake:%s ' "$i"; done)
fly() {   # who set evaluate-args...
  local who=$1 set=$2; shift 2
  [ -e "$OUT/tune/${who}_${set}/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$OUT/$who.pt" \
    "$@" --workers "$W" --out "$OUT/tune/${who}_${set}"
}
# shellcheck disable=SC2086  # COAST and WAKES are word lists
for who in khalasi_asis khalasi_route8; do
  fly "$who" coast --flows $COAST --layouts random --episodes 3 --seed 9000
  fly "$who" vertical --flows double_cylinder oscillating_cylinder single_cylinder --layouts vertical \
    --episodes 30 --seed 5000
  fly "$who" wakes --flows $WAKES --layouts random --episodes 5 --seed 7000
done
$PY scripts/tuning_score.py "$OUT"/tune/khalasi_*_vertical "$OUT"/tune/khalasi_*_wakes "$OUT"/tune/khalasi_*_coast \
  --against "$OUT/khalasi_asis.pt" | tee "$OUT/shipped_route_tuning.txt"
