#!/bin/sh
# The detection study on a Slurm cluster: one array task per shard, then one merge once every shard is done.
#   sh deploy/slurm-study.sh TRIALS SHARDS SEED OUT
# Each task runs `softsmart study detection --shard I/N` (trial seeds do not depend on the sharding, so the
# merged study.json equals the unsharded run's); the merge job depends on the whole array (afterok).
# SOFTSMART_STUDY_ARGS adds options to every shard's run, e.g. "--dof 2" for the 2-DOF study.
set -eu
TRIALS=${1:-10000}; SHARDS=${2:-50}; SEED=${3:-1}; OUT=${4:-$PWD/study}
BIN=${SOFTSMART_BIN:-softsmart}
ARGS=${SOFTSMART_STUDY_ARGS:-}
mkdir -p "$OUT"
array=$(sbatch --parsable --array=1-"$SHARDS" --cpus-per-task=2 --time=00:30:00 --job-name=softsmart-study \
  --output="$OUT/shard-%a.log" \
  --wrap="$BIN study detection $ARGS --trials $TRIALS --seed $SEED --shard \${SLURM_ARRAY_TASK_ID}/$SHARDS --out $OUT/shard-\${SLURM_ARRAY_TASK_ID}")
dirs=$(seq -f "$OUT/shard-%g" 1 "$SHARDS" | tr '\n' ' ')
sbatch --dependency=afterok:"$array" --job-name=softsmart-study-merge --output="$OUT/merge.log" \
  --wrap="$BIN study merge $dirs --out $OUT/merged"
echo "submitted array $array ($SHARDS shards of $TRIALS trials, seed $SEED); the merged study will be in $OUT/merged"
