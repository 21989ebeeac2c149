# Sourced by the tune_route*.sh and tune_stage*.sh scripts: stage 6's 210 tuning episodes (docs/generalisation.md), never the
# benchmark's or Table I's: 90 vertical on the three wakes (seed 5000), 60 on the held-out wakes
# wake:1000000-1000011 (random layout, seed 7000), 60 on the coastal family worlds of scripts/coast_worlds.py
# (random layout, seed 9000).  Needs PY; fly_tuning OUT WHO WORKERS flies OUT/WHO.pt into OUT/tune/WHO_{set}
# (fly_upstream likewise into WHO_upstream)
# (a set with records.json is not flown again).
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
