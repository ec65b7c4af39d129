#!/usr/bin/env bash
# Hopsan's instructions per simulation step, measured as bench/speed.sh measures hscara's
# (callgrind instruction counts, which the machine's load does not change), for the
# comparison in docs/solvers.md. It runs the Hopsan binary you have (hopsancli -m MODEL,
# the model's own start, step and stop times); it builds and downloads nothing.
#   usage: bench/hopsan_step.sh HOPSANCLI MODEL.hmf STEPS [MODEL_SHORT.hmf]
#   MODEL.hmf        the model to time (e.g. your rig-p2 model: valve, two volumes, vane
#                    motor, load, P position loop, 10 us step, 1 s: STEPS 100000)
#   MODEL_SHORT.hmf  the same model stopped after one step: its count (loading, setup,
#                    output) is subtracted, leaving the loop's
# Without a hopsancli it says so and exits 0 (nothing to compare).
set -euo pipefail
cli="${1:-}"
model="${2:-}"
steps="${3:-}"
short="${4:-}"
if [ -z "$cli" ] || [ ! -x "$cli" ]; then
  echo "hopsan_step.sh: no Hopsan binary given or not executable ('${cli}'): skipped"
  echo "  usage: bench/hopsan_step.sh HOPSANCLI MODEL.hmf STEPS [MODEL_SHORT.hmf]"
  exit 0
fi
if [ -z "$model" ] || [ ! -r "$model" ]; then
  echo "hopsan_step.sh: no readable Hopsan model given ('${model}'): skipped"
  exit 0
fi
command -v valgrind >/dev/null || { echo "hopsan_step.sh: valgrind is needed"; exit 2; }
case "$steps" in ''|0|*[!0-9]*) echo "hopsan_step.sh: STEPS (the model's steps) must be a positive integer"; exit 2;; esac
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
count() { # instructions of one hopsancli run of the model given
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg" "$cli" -m "$1" \
    >"$tmp/log" 2>&1 || { echo "hopsan_step.sh: $cli failed:"; tail -5 "$tmp/log"; exit 1; }
  callgrind_annotate "$tmp/cg" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1; exit}'
}
full=$(count "$model")
base=0
[ -n "$short" ] && base=$(count "$short")
awk -v f="$full" -v s="$base" -v n="$steps" 'BEGIN {
  printf "Hopsan: %d instructions, %d of them fixed costs (short model), %d steps: %.0f "
         "instructions per step\n", f, s, n, (f - s) / n }'
