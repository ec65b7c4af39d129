#!/usr/bin/env bash
# The test suite: Release build + ctest; the installed library's consumer tests (examples
# through pkg-config and find_package, C and C++, and the Python package); a clang
# Release build (hscara as a subproject of another CMake project) + ctest; then the
# suite under AddressSanitizer and UndefinedBehaviorSanitizer. Installs missing
# packages first.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
bash "$here/scripts/setup.sh"
jobs="$(nproc)"
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release -DHSCARA_WERROR=ON >/dev/null
cmake --build "$here/build" -j"$jobs"
(cd "$here/build" && ctest --output-on-failure -j"$jobs")
echo "== install: examples and Python against the installed library =="
bash "$here/scripts/test_install.sh" "$here/build"
if command -v clang >/dev/null; then
  echo "== clang build (add_subdirectory, LTO) =="
  CC=clang CXX=clang++ cmake -S "$here/tests/consumer" -B "$here/build-clang" \
        -DHSCARA_SOURCE_DIR="$here" -DHSCARA_BUILD_TESTS=ON -DCMAKE_BUILD_TYPE=Release \
        -DHSCARA_WERROR=ON >/dev/null
  cmake --build "$here/build-clang" -j"$jobs"
  (cd "$here/build-clang" && ctest --output-on-failure -j"$jobs")
else
  echo "clang not installed: clang build skipped (scripts/setup.sh installs it)"
fi
echo "== sanitizer build (ASan + UBSan) =="
cmake -S "$here" -B "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHSCARA_SANITIZE=ON \
      -DHSCARA_WERROR=ON >/dev/null
cmake --build "$here/build-asan" -j"$jobs"
(cd "$here/build-asan" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j"$jobs")
