#!/usr/bin/env bash
# The end of a generalist lineage (docs/generalisation.md, stage 5's rule, fixed before its results):
#   1. the snapshot: scripts/select_generalist.py (stage 3's rule) over the run's eval.csv, and its curves;
#   2. the candidate: the snapshot pick against INCUMBENT on stage 4d's 150 tuning episodes (90 vertical at
#      seed 5000, 60 on the held-out wakes wake:1000000-1000011, random layout, seed 7000), scripts/tuning_score.py;
#   3. only for a new candidate, for the shipping condition: Table I's first 50 vertical episodes per wake against the shipped records
#      (scripts/compare_to_shipped.py) and the 20-episode generalisation benchmark beside the shipped policy
#      (the shipped and baseline chunks are read back from results/generalisation_n20/chunks.jsonl).
# Every step writes under OUT_DIR; a step whose output exists is skipped, so the script resumes.
#   bash scripts/finish_generalist.sh RUN_DIR OUT_DIR INCUMBENT.pt [FIGURE.png]
# Stage 5's, against the 4e candidate behind the 4 m onshore floor (as it was compared in stages 4e and 4f):
#   .venv/bin/python scripts/shield_policy.py docs/training/khalasi_general_full/candidate_200k.pt \
#     runs/pick_4e_on4.pt --speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4
#   bash scripts/finish_generalist.sh runs/khalasi_general_balanced runs/stage5 runs/pick_4e_on4.pt \
#     docs/figures/generalist_stage5.png
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: bash scripts/finish_generalist.sh RUN_DIR OUT_DIR INCUMBENT.pt [FIGURE.png]" >&2
  exit 2
fi
RUN=$1 OUT=$2 INC=$3 FIG=${4:-}
PY=${PY:-.venv/bin/python}
W=${WORKERS:-2}
for f in "$RUN/eval.csv" "$INC"; do
  [ -e "$f" ] || { echo "finish_generalist: $f does not exist" >&2; exit 2; }
done
mkdir -p "$OUT"
export OMP_NUM_THREADS=1

if [ ! -e "$OUT/pick.pt" ]; then
  $PY scripts/select_generalist.py "$RUN" ${FIG:+--plot "$FIG"} | tee "$OUT/selection.txt"
  PICK=$(sed -n 's/^candidate: .*: \([^ ]*\.pt\)$/\1/p' "$OUT/selection.txt" | tail -1)
  [ -n "$PICK" ] || { echo "finish_generalist: no candidate line in $OUT/selection.txt" >&2; exit 1; }
  cp "$PICK" "$OUT/pick.pt"
fi
[ -e "$OUT/incumbent.pt" ] || cp "$INC" "$OUT/incumbent.pt"

WAKES=$(for i in $(seq 1000000 1000011); do printf 'wake:%s ' "$i"; done)
for who in pick incumbent; do        # one folder per controller: the incumbent's can be flown ahead of time
  [ -e "$OUT/tune/${who}_vertical/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$OUT/$who.pt" \
    --flows double_cylinder oscillating_cylinder single_cylinder --layouts vertical --episodes 30 --seed 5000 \
    --workers "$W" --out "$OUT/tune/${who}_vertical"
  # shellcheck disable=SC2086  # WAKES is a word list
  [ -e "$OUT/tune/${who}_wakes/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$OUT/$who.pt" \
    --flows $WAKES --layouts random --episodes 5 --seed 7000 --workers "$W" --out "$OUT/tune/${who}_wakes"
done
$PY scripts/tuning_score.py "$OUT"/tune/*_vertical "$OUT"/tune/*_wakes --against "$OUT/incumbent.pt" \
  | tee "$OUT/candidate_tuning.txt"
WIN=$(sed -n 's/^winner: //p' "$OUT/candidate_tuning.txt")
if [ "$WIN" = "$OUT/incumbent.pt" ]; then
  echo "finish_generalist: the incumbent keeps its place ($OUT/candidate_tuning.txt); no new candidate to report"
  exit 0
fi

[ -e "$OUT/table1/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$WIN" \
  --flows single_cylinder double_cylinder oscillating_cylinder --layouts vertical --episodes 50 \
  --workers "$W" --out "$OUT/table1"
$PY scripts/compare_to_shipped.py "$OUT/table1" | tee "$OUT/table1.md"

if [ ! -e "$OUT/gen_n20/generalisation_records.json" ]; then
  mkdir -p "$OUT/gen_n20"
  [ -e "$OUT/gen_n20/chunks.jsonl" ] || cp results/generalisation_n20/chunks.jsonl "$OUT/gen_n20/chunks.jsonl"
  $PY -m khalasi_policy.generalisation --part benchmark --policy khalasi --policy "$WIN" --episodes 20 \
    --chunk 5 --workers "$W" --out "$OUT/gen_n20"
fi
echo "finish_generalist: candidate $WIN; $OUT/candidate_tuning.txt, $OUT/table1.md, $OUT/gen_n20/generalisation.md"
