#!/bin/sh
# Benchmark rgf-planner beside the CasADi + IPOPT reference, in the same session.
#   testkit/scripts/planner-bench.sh [PLANNER_SET_DIR] [OUT_DIR] [REPEAT]
# Needs: python3 with casadi + numpy (pip install casadi numpy), a release build of
# rgf-planner-bench (cargo build -p rgf-testkit --bin rgf-planner-bench --release;
# CARGO_TARGET_DIR honoured; RGF_PLANNER_BENCH_BIN, or the older RGF_PLANNER_BIN, names
# another binary).
# Writes OUT_DIR/{ref_cold,ref_warm}.{jsonl,tsv}, OUT_DIR/planner.jsonl, OUT_DIR/summary.json.
set -eu
HERE=$(cd "$(dirname "$0")" && pwd)
SET=${1:-$HERE/../../testdata/planner-set}
OUT=${2:-/tmp/rgf-planner-bench}
REPEAT=${3:-3}
BIN=${RGF_PLANNER_BENCH_BIN:-${RGF_PLANNER_BIN:-${CARGO_TARGET_DIR:-$HERE/../../target}/release/rgf-planner-bench}}
mkdir -p "$OUT"
rm -f "$OUT"/ref_cold.tsv "$OUT"/ref_warm.tsv
cd "$SET"
echo "load before: $(cat /proc/loadavg)" >&2
python3 tools/ipopt_ref.py --problem dev/single_*.json dev/seq_*.json --repeat "$REPEAT" --log "$OUT/ref_cold.tsv" > "$OUT/ref_cold.jsonl"
python3 tools/ipopt_ref.py --problem dev/seq_*.json --warm --repeat "$REPEAT" --log "$OUT/ref_warm.tsv" > "$OUT/ref_warm.jsonl"
echo "load after reference: $(cat /proc/loadavg)" >&2
# the bench exits 1 when any answer is "solved" with max_violation > 1e-4 (wrong_answers > 0)
rc=0
"$BIN" --dir dev --ref-cold "$OUT/ref_cold.jsonl" --ref-warm "$OUT/ref_warm.jsonl" \
    --best results/dev_multistart.tsv --repeat "$REPEAT" --out "$OUT/planner.jsonl" > "$OUT/summary.json" || rc=$?
echo "load after planner: $(cat /proc/loadavg)" >&2
cat "$OUT/summary.json"
exit "$rc"
