#!/usr/bin/env bash
# Runs one libFuzzer target deterministically (a fixed -seed and -runs) on its seed
# corpus: the committed regression inputs in seeds/KIND/ plus, generated here, the
# built-in scenarios as `hscara params` prints them (KIND scenario) or one KEY=VALUE per
# registry key with the default value (KIND set), or the study files of studies/ and a
# small grid study on each built-in scenario (KIND study, with studies/ as the directory
# of relative paths: HSCARA_FUZZ_DIR). Fails on a crash, a leak, undefined
# behaviour (the fuzz build has -fno-sanitize-recover), a timeout of one input or too
# much memory. A ctest test of the fuzz build (HSCARA_FUZZ=ON, see CMakeLists.txt).
# KIND record and resultsdb take only their committed seeds (a record or database that
# hscara writes holds the whole scenario, too long for -max_len).
#   usage: run.sh FUZZER scenario|set|study|record|resultsdb HSCARA RUNS
set -euo pipefail
fuzzer="$1" kind="$2" hscara="$3" runs="$4"
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/corpus" "$work/seeds"
cp "$here/seeds/$kind/"* "$work/seeds/"
names=$("$hscara" list | awk '{ print $1 }')
[ -n "$names" ] || { echo "run.sh: 'hscara list' printed no scenario" >&2; exit 1; }
for name in $names; do
  case "$kind" in
  scenario) "$hscara" params "$name" >"$work/seeds/builtin-$name.yaml" ;;
  study)
    printf 'scenario: %s\ngrid:\n  keys:\n    control.joint1.kp: [1, 2]\n' "$name" \
      >"$work/seeds/builtin-$name.yaml" ;;
  set)
    # dotted KEY=VALUE lines from the nesting of the printed scenario (2 spaces a level)
    "$hscara" params "$name" | awk -v dir="$work/seeds" -v name="$name" '
      /^ *#/ || !/:/ { next }
      { match($0, /^ */); level = RLENGTH / 2
        line = substr($0, RLENGTH + 1); sub(/ *#.*/, "", line)
        k = substr(line, 1, index(line, ":") - 1); v = substr(line, index(line, ":") + 1)
        sub(/^ +/, "", v); path[level] = k; key = k
        for (i = level - 1; i >= 0; --i) key = path[i] "." key
        if (v != "") printf "%s=%s", key, v > (dir "/" name "-" ++n ".txt") }'
    ;;
  esac
done
if [ "$kind" = study ]; then
  cp "$here/../../studies/"*.yaml "$work/seeds/"
  export HSCARA_FUZZ_DIR="$here/../../studies"
fi
echo "fuzz_$kind: $(ls "$work/seeds" | wc -l) seeds, $runs runs"
# -seed and -runs fix the run; -timeout: one input longer than 10 s is a hang; the
# sanitizers' options make a leak or undefined behaviour fatal
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
export TMPDIR="$work" # the record and database targets write each input to a file there
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
"$fuzzer" -seed=1 -runs="$runs" -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
  -print_final_stats=1 -artifact_prefix="$work/" "$work/corpus" "$work/seeds" \
  > "$work/log.txt" 2>&1 || {
  status=$?
  tail -n 60 "$work/log.txt" >&2
  for a in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
    [ -e "$a" ] || continue
    mkdir -p fuzz-artifacts
    cp "$a" fuzz-artifacts/
    echo "fuzz_$kind: input kept in $PWD/fuzz-artifacts/$(basename "$a")" >&2
  done
  exit "$status"
}
grep -E "^stat::(number_of_executed_units|average_exec_per_sec|peak_rss_mb)" "$work/log.txt"
echo "fuzz_$kind: passed"
