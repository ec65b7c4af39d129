#!/usr/bin/env bash
# Scenario loading time against file size: files of N keys (N = 2,500 ... 30,000, up to
# the 1 MiB limit), each read in full by `hscara params` (the whole file is parsed before
# the first unknown key is reported). Prints the median wall time of 7 runs per size,
# the same less the median for an empty file (process start-up), and that per 1,000
# keys, which stays flat if loading is linear. A program, not a test.
#   usage: bench/scenario_load.sh [path/to/hscara]
set -euo pipefail
bin="${1:-$(cd "$(dirname "$0")/.." && pwd)/build/hscara}"
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
now() { date +%s.%N; }
# median wall time of 7 runs of `hscara params FILE`
median_time() {
  for _ in 1 2 3 4 5 6 7; do
    t0=$(now)
    "$bin" params "$1" >/dev/null 2>&1 || true
    t1=$(now)
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.6f\n", b - a }'
  done | sort -g | awk '{ v[NR] = $1 } END { print v[4] }'
}
: >"$dir/empty.yaml"
base=$(median_time "$dir/empty.yaml")
printf '%8s %10s %10s %12s %16s\n' keys bytes median_s less_empty_s s_per_1000_keys
printf '%8d %10d %10.4f %12s %16s\n' 0 0 "$base" - -
for n in 2500 5000 10000 20000 30000; do
  f="$dir/keys$n.yaml"
  awk -v n="$n" 'BEGIN { print "plant:"; for (i = 0; i < n; ++i) printf "  unknown_key_number_%06d: 1.0\n", i }' >"$f"
  med=$(median_time "$f")
  awk -v n="$n" -v b="$(stat -c %s "$f")" -v m="$med" -v z="$base" \
    'BEGIN { printf "%8d %10d %10.4f %12.4f %16.5f\n", n, b, m, m - z, (m - z) * 1000 / n }'
done
