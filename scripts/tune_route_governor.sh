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
source scripts/tuning_sets.sh
for who in route8_gov0.8 route8_gov1.2; do fly_tuning "$OUT" "$who" "$W"; done
$PY scripts/tuning_score.py "$OUT"/tune/route8*_vertical "$OUT"/tune/route8*_wakes "$OUT"/tune/route8*_coast \
  --against "$OUT/route8.pt" | tee "$OUT/governor_tuning.txt"
