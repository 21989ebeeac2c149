#!/usr/bin/env bash
# Stage 8's rule (docs/generalisation.md): the shipped policy behind the deadline-aware shield (sac.shield_deadline
# f = 1.0, 0.8, 0.6, 0.4) on stage 6's 210 tuning episodes and 64 upstream legs on the eight strong held-out wakes,
# against stage 6's shipped policy (f = 0, flown again here: its 210 records equal stage 6's); scripts/tuning_score.py
# names the winner.
#   bash scripts/tune_stage8.sh OUT [WORKERS]
set -euo pipefail
OUT=${1:?usage: tune_stage8.sh OUT [WORKERS]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$OUT/tune"
source scripts/tuning_sets.sh    # BASE, the tuning sets
MAP=(--speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4 --route 8 --governor 0.8)
INC=route8_gov0.8
# stage 6's shipped policy: its networks and action map with no deadline (the shipped file before or after stage 8)
[ -e "$OUT/$INC.pt" ] || $PY scripts/shield_policy.py "$BASE" "$OUT/$INC.pt" "${MAP[@]}" >/dev/null
WHO=("$INC")
for f in 1.0 0.8 0.6 0.4; do
  $PY scripts/shield_policy.py "$BASE" "$OUT/deadline$f.pt" "${MAP[@]}" --deadline "$f" >/dev/null
  WHO+=("deadline$f")
done
sets=()
for who in "${WHO[@]}"; do
  fly_stage8 "$OUT" "$who" "$W"
  mapfile -t -O "${#sets[@]}" sets < <(stage8_folders "$OUT/tune/$who")
done
$PY scripts/tuning_score.py "${sets[@]}" --against "$OUT/$INC.pt" --cap _vertical=1.05 | tee "$OUT/stage8_tuning.txt"
