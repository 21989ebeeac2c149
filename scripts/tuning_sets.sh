# Sourced by the tune_route*.sh and tune_stage*.sh scripts and the stage scripts in docs/training: stage 6's 210
# tuning episodes (docs/generalisation.md), never the benchmark's or Table I's: 90 vertical on the three wakes
# (seed 5000), 60 on the held-out wakes wake:1000000-1000011 (random layout, seed 7000), 60 on the coastal family
# worlds of scripts/coast_worlds.py (random layout, seed 9000).  Needs PY; fly_tuning OUT WHO WORKERS flies
# OUT/WHO.pt into OUT/tune/WHO_{set} (fly_upstream likewise into WHO_upstream; a set with records.json is not
# flown again).
# BASE: the variants' networks, stage 6's committed file.  `khalasi` itself carries the shipped action map, and a
# setting a variant's flags leave out (e.g. --ahead-only) would be kept from it, so variants built from it would
# change with each ship.
BASE=${BASE:-docs/training/khalasi_general_full/candidate_200k.pt}
COAST=$($PY scripts/coast_worlds.py)
WAKES=$(for i in $(seq 1000000 1000011); do printf 'wake:%s ' "$i"; done)

fly_tuning() {
  local out=$1 who=$2 w=$3
  _fly "$out" "$who" "$w" vertical --flows double_cylinder oscillating_cylinder single_cylinder \
    --layouts vertical --episodes 30 --seed 5000
  # shellcheck disable=SC2086  # COAST and WAKES are word lists
  _fly "$out" "$who" "$w" coast --flows $COAST --layouts random --episodes 3 --seed 9000
  # shellcheck disable=SC2086
  _fly "$out" "$who" "$w" wakes --flows $WAKES --layouts random --episodes 5 --seed 7000
}

# stage 8's 64 upstream legs (layout upstream) on eight strong held-out wakes, seed 7100
UPSTREAM=(wake:1000001 wake:1000002 wake:1000006 wake:1000009 wake:1000013 wake:1000017 wake:1000022 wake:1000023)

fly_upstream() {
  _fly "$1" "$2" "$3" upstream --flows "${UPSTREAM[@]}" --layouts upstream --episodes 8 --seed 7100
}

# fly_stage8 OUT WHO WORKERS: stage 8's four tuning sets (stage 6's three and the upstream legs); stage8_folders
# PREFIX lists their record folders (PREFIX_vertical ... PREFIX_upstream)
fly_stage8() {
  fly_upstream "$1" "$2" "$3"
  fly_tuning "$1" "$2" "$3"
}

stage8_folders() {
  local set
  for set in vertical wakes coast upstream; do printf '%s\n' "${1}_$set"; done
}

_fly() {
  local out=$1 who=$2 w=$3 set=$4; shift 4
  [ -e "$out/tune/${who}_${set}/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$out/$who.pt" \
    "$@" --workers "$w" --out "$out/tune/${who}_${set}"
}

# The checks a test-time stage runs after its tuning set (docs/generalisation.md, stages 19-22), each into OUT and
# not flown again once its records exist: fly_table1 OUT CAND WORKERS (check (a): Table I's 100-episode vertical and
# L-shaped cells), fly_grid OUT CAND WORKERS (check (a): the grid, 500 episodes per flow at seed 0), fly_confirm OUT
# CAND BASE WORKERS (check (b): 30 fresh episodes per benchmark case at BASE, beside the shipped policy).
TABLE1_FLOWS=(single_cylinder double_cylinder oscillating_cylinder)

fly_table1() {
  [ -e "$1/table1/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$2" --flows "${TABLE1_FLOWS[@]}" \
    --layouts vertical l_shaped --episodes 100 --workers "$3" --out "$1/table1"
}

fly_grid() {
  [ -e "$1/table1_grid/records.json" ] || $PY -m khalasi_policy.evaluate --controllers "$2" \
    --flows "${TABLE1_FLOWS[@]}" --layouts grid --episodes 500 --workers "$3" --out "$1/table1_grid"
}

fly_confirm() {
  $PY -m khalasi_policy.generalisation --part benchmark --policy khalasi --policy "$2" --episodes 30 --seed "$3" \
    --chunk 5 --workers "$4" --out "$1/confirm"
}

# score_stage8 OUT NAME CAND INCUMBENT_PREFIX INCUMBENT TXT WORKERS: fly CAND (copied to OUT/NAME.pt) on stage 8's
# four sets and score it by tuning_score.py beside an incumbent's committed records (INCUMBENT_PREFIX_{set}, flown
# under the controller name INCUMBENT), the vertical capped at 1.05x per flow; the score also goes to TXT
score_stage8() {
  local out=$1 name=$2 cand=$3 prefix=$4 incumbent=$5 txt=$6 w=$7 sets
  cmp -s "$cand" "$out/$name.pt" || cp "$cand" "$out/$name.pt"
  fly_stage8 "$out" "$name" "$w"
  mapfile -t sets < <(stage8_folders "$prefix"; stage8_folders "$out/tune/$name")
  $PY scripts/tuning_score.py "${sets[@]}" --against "$incumbent" --cap-per-flow _vertical=1.05 | tee "$txt"
}
