#!/usr/bin/env bash
# Goal ratios of docs/solvers.md: this build against another (e.g. main built in a
# separate directory), alternating runs, medians. Prints the simulation loop time (the
# summary's "simulated in X s") and the whole process's CPU time for each configuration.
#   usage: bench/compare_main.sh OTHER_HSCARA [runs]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
new="$here/build/hscara" old="$1" runs="${2:-5}"
tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
run() { # binary label args...
  local bin="$1" label="$2"; shift 2
  for i in $(seq "$runs"); do
    /usr/bin/time -f "%U %S" -o "$tmp/t" "$bin" run "$@" -o "$tmp/o" > "$tmp/s" 2>/dev/null || { echo "$label failed"; return; }
    loop=$(sed -n 's/.* simulated in \([0-9.e+-]*\) s wall.*/\1/p' "$tmp/s")
    cpu=$(awk '{print $1+$2}' "$tmp/t")
    echo "$label $loop $cpu"
  done
}
{
  for cfg in "rig-p2" "line-compensated" ; do
    run "$old" "main|$cfg|rk4-sampled" "$cfg"
    run "$new" "this|$cfg|rk4-sampled" "$cfg"
  done
  run "$new" "this|rig-p2|dopri5-continuous" rig-p2 --set control.evaluation=continuous --set solver.method=dopri5 --set solver.rtol=1e-6
  run "$new" "this|line-compensated|bdf-continuous-1e-6" line-compensated --set control.evaluation=continuous --set solver.method=bdf --set solver.rtol=1e-6
} > "$tmp/all"
python3 - "$tmp/all" <<'PY'
import sys, statistics as st, collections
d = collections.defaultdict(list)
for line in open(sys.argv[1]):
    p = line.split()
    if len(p) == 3: d[p[0]].append((float(p[1]), float(p[2])))
print("%-45s %14s %14s" % ("build|scenario|method", "loop s (med)", "process CPU s"))
for k, v in d.items():
    print("%-45s %14.4g %14.4g" % (k, st.median(x for x, _ in v), st.median(y for _, y in v)))
PY
