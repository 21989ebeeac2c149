#!/usr/bin/env bash
# Stage 7a's rule (docs/generalisation.md): stage 5's balanced lineage's snapshots at 600k-1M (80k apart) behind
# the shipped action map (route 8 m, governor 0.8 m/s) on stage 6's 210 tuning episodes, against route8_gov0.8
# (the shipped policy); scripts/tuning_score.py names the winner.  With a 7b pick (PICK=path/to/policy.pt) that
# flies the same episodes as route7b.  INCUMBENT names the incumbent as its records do (default OUT/route8_gov0.8.pt,
# the shipped policy flown here; stage 7 reused stage 6's records: INCUMBENT=runs/stage6/route8_gov0.8.pt).
#   bash scripts/tune_stage7.sh OUT [WORKERS]
set -euo pipefail
OUT=${1:?usage: tune_stage7.sh OUT [WORKERS]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
SNAPS=${SNAPS:-runs/khalasi_general_balanced/snapshots}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$OUT"
source scripts/tuning_sets.sh    # BASE, the tuning sets
SHIELD=(--speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4 --route 8 --governor 0.8)
# stage 6's shipped policy: its networks and action map without stage 8's deadline (the same file either side of it)
[ -e "$OUT/route8_gov0.8.pt" ] || $PY scripts/shield_policy.py "$BASE" "$OUT/route8_gov0.8.pt" "${SHIELD[@]}" >/dev/null
WHO=(route8_gov0.8)
for s in 00600012 00680008 00760004 00840000 00920010 01000006; do
  $PY scripts/shield_policy.py "$SNAPS/policy_$s.pt" "$OUT/bal${s#00}.pt" "${SHIELD[@]}" >/dev/null
  WHO+=("bal${s#00}")
done
if [ -n "${PICK:-}" ]; then $PY scripts/shield_policy.py "$PICK" "$OUT/route7b.pt" "${SHIELD[@]}" >/dev/null; WHO+=(route7b); fi
for who in "${WHO[@]}"; do fly_tuning "$OUT" "$who" "$W"; done
sets=()
for who in "${WHO[@]}"; do sets+=("$OUT/tune/${who}_vertical" "$OUT/tune/${who}_wakes" "$OUT/tune/${who}_coast"); done
$PY scripts/tuning_score.py "${sets[@]}" --against "${INCUMBENT:-$OUT/route8_gov0.8.pt}" | tee "$OUT/stage7_tuning.txt"
