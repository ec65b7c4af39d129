#!/usr/bin/env bash
# The main job: build, then run the built-in default scenario (paper 000's 0.47 m line on
# the twisting column with set-point modification). Extra arguments go to `hscara run`.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bash "$here/scripts/build.sh"
cd "$here"
exec "$here/build/hscara" run "$@"
