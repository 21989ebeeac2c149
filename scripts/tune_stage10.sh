#!/usr/bin/env bash
# Stage 10's rule (docs/generalisation.md): four variants of stage 9's up0.5 (no astern in open water, a shield
# speed against the current, both) on stage 8's 274 tuning episodes, scored against up0.5's committed records
# (docs/training/stage8/tune/up0.5_*); scripts/tuning_score.py gives the counts, impulses and the per-wake cap.
#   bash scripts/tune_stage10.sh OUT [WORKERS [VARIANT ...]]   (default: stage 10's four; any other by its name,
#   or a policy file by its path)
# TXT names the score file in OUT (default stage10_tuning.txt).  A later flag overrides UP05's (--speed, --governor).
set -euo pipefail
OUT=${1:?usage: tune_stage10.sh OUT [WORKERS [VARIANT ...]]}
W=${2:-1}
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$OUT/tune"
source scripts/tuning_sets.sh    # BASE, the tuning sets
UP05=(--speed 0.4 --floor 0 --gain 1 --avoid 8 --onshore 4 --route 8 --governor 0.8 --deadline 0.5 --deadline-upstream)
# A variant's name is its flags, one token per flag joined by "_" (ahead8_ups1.2_uc8_crab1.2_nu: --ahead-only 8
# --upstream-speed 1.2 --upstream-clearance 8 --crab 1.2 --crab-not-upstream; on12_of: --onshore 12 --onshore-full),
# so a new variant needs no new line here.
flags_of() {
  local tok toks out=()
  IFS=_ read -ra toks <<< "$1"
  for tok in "${toks[@]}"; do
    case $tok in
      ahead*) out+=(--ahead-only "${tok#ahead}") ;;
      ups*) out+=(--upstream-speed "${tok#ups}") ;;
      uc*) out+=(--upstream-clearance "${tok#uc}") ;;
      crab*) out+=(--crab "${tok#crab}") ;;
      nu) out+=(--crab-not-upstream) ;;
      gov*) out+=(--governor "${tok#gov}") ;;
      s[0-9]*) out+=(--speed "${tok#s}") ;;
      on[0-9]*) out+=(--onshore "${tok#on}") ;;
      of) out+=(--onshore-full) ;;
      pace[0-9]*) out+=(--pace "${tok#pace}") ;;
      pc[0-9]*) out+=(--pace-current "${tok#pc}") ;;
      pcl[0-9]*) out+=(--pace-clearance "${tok#pcl}") ;;
      *) echo "tune_stage10: no flag for '$tok' in variant '$1'" >&2; return 2 ;;
    esac
  done
  echo "${out[*]}"
}
WHO=(ahead8 ups0.6 ups0.8 ahead8_ups0.6)
[ $# -gt 2 ] && WHO=("${@:3}")
# A VARIANT that is a policy file (PATH.pt, e.g. a trained snapshot, which carries its own action map) flies as
# it is, under its file name without .pt.
NAMES=()
for who in "${WHO[@]}"; do
  if [[ $who == *.pt ]]; then
    name=$(basename "${who%.pt}")
    cmp -s "$who" "$OUT/$name.pt" || cp "$who" "$OUT/$name.pt"
    NAMES+=("$name")
    continue
  fi
  flags=$(flags_of "$who")
  # shellcheck disable=SC2086  # the variant's flags are a word list
  $PY scripts/shield_policy.py "$BASE" "$OUT/$who.pt" "${UP05[@]}" $flags >/dev/null
  NAMES+=("$who")
done
mapfile -t sets < <(stage8_folders docs/training/stage8/tune/up0.5)
for who in "${NAMES[@]}"; do
  fly_stage8 "$OUT" "$who" "$W"
  mapfile -t -O "${#sets[@]}" sets < <(stage8_folders "$OUT/tune/$who")
done
$PY scripts/tuning_score.py "${sets[@]}" --against runs/stage8/up0.5.pt --cap-per-flow _vertical=1.05 \
  | tee "$OUT/${TXT:-stage10_tuning.txt}"
