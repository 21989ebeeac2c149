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
source scripts/tuning_sets.sh
for who in khalasi_asis khalasi_route8; do fly_tuning "$OUT" "$who" "$W"; done
$PY scripts/tuning_score.py "$OUT"/tune/khalasi_*_vertical "$OUT"/tune/khalasi_*_wakes "$OUT"/tune/khalasi_*_coast \
  --against "$OUT/khalasi_asis.pt" | tee "$OUT/shipped_route_tuning.txt"
