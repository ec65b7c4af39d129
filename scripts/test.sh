#!/usr/bin/env bash
# The test suite: Release build + ctest, then the same suite under AddressSanitizer and
# UndefinedBehaviorSanitizer. Installs missing packages first.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bash "$here/scripts/setup.sh"
jobs="$(nproc)"
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release -DHSCARA_WERROR=ON >/dev/null
cmake --build "$here/build" -j"$jobs"
(cd "$here/build" && ctest --output-on-failure -j"$jobs")
echo "== sanitizer build (ASan + UBSan) =="
cmake -S "$here" -B "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHSCARA_SANITIZE=ON \
      -DHSCARA_WERROR=ON >/dev/null
cmake --build "$here/build-asan" -j"$jobs"
(cd "$here/build-asan" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j"$jobs")
