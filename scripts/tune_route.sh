#!/usr/bin/env bash
# Stage 6's rule (docs/generalisation.md): the 4e candidate with the chart route off, at 4 m or at 8 m
# clearance, on stage 4d's 150 tuning episodes and 60 coastal ones (the first 20 family worlds with land
# from family:2000000, random layout, 3 each at seed 9000); scripts/tuning_score.py names the winner.
#   bash scripts/tune_route.sh OUT [WORKERS]     (resumable: a folder with records.json is not flown again)
set -euo pipefail
OUT=${1:?usage: tune_route.sh OUT [WORKERS]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
BASE=docs/training/khalasi_general_full/candidate_200k.pt
SHIELD=(--speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4)
mkdir -p "$OUT/tune"
$PY scripts/shield_policy.py "$BASE" "$OUT/route0.pt" "${SHIELD[@]}" >/dev/null
for c in 4 8; do $PY scripts/shield_policy.py "$BASE" "$OUT/route$c.pt" "${SHIELD[@]}" --route "$c" >/dev/null; done
source scripts/tuning_sets.sh
for who in route0 route4 route8; do fly_tuning "$OUT" "$who" "$W"; done
$PY scripts/tuning_score.py "$OUT"/tune/route[048]_vertical "$OUT"/tune/route[048]_wakes "$OUT"/tune/route[048]_coast \
  --against "$OUT/route0.pt" | tee "$OUT/route_tuning.txt"
