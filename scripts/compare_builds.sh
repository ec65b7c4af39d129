#!/usr/bin/env bash
# Two builds of hscara (e.g. gcc and clang) must compute the same numbers: every built-in
# scenario is run by both for DURATION seconds (default 0.2) and the data rows of the two
# records must be identical byte for byte (the shortest round-trip CSV makes that a
# comparison of every double). hscara contracts no floating-point operation
# (-ffp-contract=off; with the default x86-64 flags neither compiler has an FMA to
# contract into, so the option matters for builds with -march=native or -mfma and for
# FMA targets) and its vectorised loops are element-wise, so any difference is a
# compiler-dependent result: the first differing line is printed and the script fails.
#   scripts/compare_builds.sh HSCARA_A HSCARA_B [DURATION]
set -euo pipefail
a="$1" b="$2" dur="${3:-0.2}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
n=0
for s in $("$a" list | awk '{print $1}'); do
  "$a" run "$s" --set solver.duration_s="$dur" -q -o "$work/a" --name "$s" >/dev/null
  "$b" run "$s" --set solver.duration_s="$dur" -q -o "$work/b" --name "$s" >/dev/null
  if ! cmp -s <(grep -v '^#' "$work/a/$s.csv") <(grep -v '^#' "$work/b/$s.csv"); then
    echo "compare_builds: $s: the records differ ($a against $b), first difference:" >&2
    diff <(grep -v '^#' "$work/a/$s.csv") <(grep -v '^#' "$work/b/$s.csv") | head -4 >&2 || true
    exit 1
  fi
  n=$((n + 1))
done
[ "$n" -gt 0 ] || { echo "compare_builds: $a list gave no scenarios" >&2; exit 1; }
echo "compare_builds: $n built-in scenarios, ${dur} s each: identical records"
