#!/usr/bin/env bash
# Ship a candidate policy file as `khalasi` and re-render everything results/ and the README say about it, in one
# go (the steps the stage-6 ship took by hand).  Run it only after the candidate met the shipping condition
# (docs/generalisation.md); the replaced policy stays reproducible from its stage's committed files.
#
#   bash scripts/ship_policy.sh CANDIDATE.pt STORE [WORKERS]
#
# STORE: a benchmark chunk store holding the candidate's 100 episodes per case flown under the path CANDIDATE
# (e.g. `python -m khalasi_policy.generalisation --part benchmark --policy khalasi --policy CANDIDATE --episodes 100
# --chunk 5 --out DIR` after copying results/generalisation_n100/chunks.jsonl into DIR) plus the baselines' and
# khalasi_wakes's chunks.  Steps (each one resumable: a rerun flies nothing already stored):
#   1. CANDIDATE -> policies/khalasi.pt; the stores' chunks renamed to khalasi (same bytes, scripts/rename_chunks.py),
#      keeping only what the reports read; the n20 store is the n100 store's first 20 episodes per case.
#   2. both benchmark reports re-rendered from the stores; the robustness curves flown for the new policy.
#   3. make paper's full run (no oracle: its stored solve is re-rendered against the new records), the target run.
#   4. the golden actions and the README's generated blocks.
# STEPS=12 runs only those steps (default 1234), e.g. to check the stores and reports before the long paper run
# (checked so on stage 7a's candidate in a scratch clone: the reports read the candidate's stored chunks as khalasi's).
# What it cannot do: the prose in README.md / docs that quotes the shipped policy's numbers; grep for them.
set -euo pipefail
CAND=${1:?usage: ship_policy.sh CANDIDATE.pt STORE [WORKERS]}
STORE=${2:?usage: ship_policy.sh CANDIDATE.pt STORE [WORKERS]}
W=${3:-2}
STEPS=${STEPS:-1234}
PY=${PY:-.venv/bin/python}
POL=src/khalasi_policy/khalasi_policy/policies
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
[ -f "$CAND" ] || { echo "ship_policy: $CAND is not a file" >&2; exit 2; }
[ -f "$STORE" ] || { echo "ship_policy: $STORE is not a chunk store" >&2; exit 2; }
OCEAN=${KHALASI_OCEAN_DATA:-../shared/data/ocean}
[ -d "$OCEAN" ] || { echo "ship_policy: no ocean samples in $OCEAN (set KHALASI_OCEAN_DATA): the reports would leave" \
  "their cases out" >&2; exit 2; }
KEEP=(--keep khalasi khalasi_wakes astar_los go_to_goal:0.35 naive --current)

# 1. the file and the stores
if [[ $STEPS == *1* ]]; then
if ! cmp -s "$CAND" "$POL/khalasi.pt"; then cp "$CAND" "$POL/khalasi.pt"; fi
$PY scripts/rename_chunks.py "$STORE" runs/ship_n100.jsonl "$CAND=khalasi" "${KEEP[@]}"
mv runs/ship_n100.jsonl results/generalisation_n100/chunks.jsonl
$PY scripts/rename_chunks.py results/generalisation_n100/chunks.jsonl runs/ship_n20.jsonl "${KEEP[@]}" --episodes 20
mv runs/ship_n20.jsonl results/generalisation_n20/chunks.jsonl
fi

# 2. the benchmark reports (nothing left to fly) and the robustness curves (the new policy's episodes are flown)
if [[ $STEPS == *2* ]]; then
for n in 100 20; do
  $PY -m khalasi_policy.generalisation --part benchmark --policy khalasi --policy khalasi_wakes --episodes $n \
    --chunk 5 --workers "$W" --out results/generalisation_n$n
done
R=results/robustness_n20
$PY scripts/rename_chunks.py $R/robustness_chunks.jsonl runs/ship_rob.jsonl --keep khalasi khalasi_wakes --current
mv runs/ship_rob.jsonl $R/robustness_chunks.jsonl
$PY -m khalasi_policy.generalisation --part robustness --policy khalasi --policy khalasi_wakes --episodes 20 \
  --chunk 10 --workers "$W" --out $R
fi

# 3. the paper's tables and figures, the oracle's page against them, the target run
if [[ $STEPS == *3* ]]; then
$PY scripts/paper.py --no-oracle --workers "$W"
$PY scripts/paper.py --oracle-only --reuse-oracle
rm -rf results/target
$PY -m khalasi_policy.evaluate --controllers khalasi astar naive go_to_goal go_to_goal:0.35 \
  --flows single_cylinder double_cylinder oscillating_cylinder --layouts vertical --episodes 20 --seed 0 \
  --workers "$W" --out results/target
fi

# 4. goldens and the README's generated blocks
if [[ $STEPS == *4* ]]; then
$PY tests/test_golden.py --write
$PY -m khalasi_policy.readme_results
fi
echo "ship_policy: steps $STEPS done; $CAND is khalasi; now update the prose that quotes the shipped policy's numbers, and run make test"
