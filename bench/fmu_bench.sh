#!/usr/bin/env bash
# fmi2DoStep's cost against the library's own run (bench/fmu_bench.c), for the three
# variants of a scenario (default line-full), with this build's hscara and, if given,
# another build's (an earlier commit: the figure before a change; its FMU may lack the
# variant none, which is then left out).
#   usage: bench/fmu_bench.sh [SCENARIO [DURATION_S [OTHER_HSCARA]]]
#   e.g.   mkdir -p /tmp/old && git archive f63a805 | tar -x -C /tmp/old
#          cmake -S /tmp/old -B /tmp/old/build -DHSCARA_BUILD_TESTS=OFF
#          cmake --build /tmp/old/build --target hscara hscara_plant
#          bench/fmu_bench.sh line-full 0.3 /tmp/old/build/hscara
# The references variant runs without the motion controller (it plans from the
# scenario's trajectory, which that variant does not have).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
scen="${1:-line-full}" dur="${2:-0.5}" other="${3:-}"
bench="$here/build/fmu_bench"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
plain=(--set control.damping.enabled=false --set control.ff.joint1_gain=0
       --set control.ff.joint2_gain=0)
export_all() { # HSCARA LABEL
  local h="$1" label="$2" dirs=()
  for v in valves references none; do
    local extra=()
    [ "$v" = references ] && extra=("${plain[@]}")
    if "$h" fmu "$scen" --inputs "$v" "${extra[@]}" -q -o "$tmp/$label-$v.fmu" 2>/dev/null; then
      mkdir "$tmp/$label-$v" && (cd "$tmp/$label-$v" && unzip -q "../$label-$v.fmu")
      dirs+=("$tmp/$label-$v")
    fi
  done
  echo "== $label: $h"
  "$bench" --duration "$dur" --runs 3 "${dirs[@]}"
}
[ -n "$other" ] && export_all "$other" before
export_all "$here/build/hscara" after
