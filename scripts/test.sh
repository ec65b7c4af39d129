#!/usr/bin/env bash
# The test suite: Release build + ctest; the installed library's consumer tests (examples
# through pkg-config and find_package, C and C++, and the Python package); a clang
# Release LTO build (hscara as a subproject of another CMake project) whose records of
# every built-in scenario must equal the gcc build's byte for byte; the suite
# under AddressSanitizer and UndefinedBehaviorSanitizer; then the fuzz targets once
# (clang). Installs missing packages first.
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
  echo "== clang build (add_subdirectory, LTO): its records against gcc's =="
  CC=clang CXX=clang++ cmake -S "$here/tests/consumer" -B "$here/build-clang" \
        -DHSCARA_SOURCE_DIR="$here" -DHSCARA_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=Release \
        -DHSCARA_WERROR=ON >/dev/null
  cmake --build "$here/build-clang" -j"$jobs"
  (cd "$here/build-clang" && ctest --output-on-failure -j"$jobs")
  bash "$here/scripts/compare_builds.sh" "$here/build/hscara" "$here/build-clang/hscara/hscara"
else
  echo "clang not installed: clang build skipped (scripts/setup.sh installs it)"
fi
echo "== sanitizer build (ASan + UBSan) =="
cmake -S "$here" -B "$here/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHSCARA_SANITIZE=ON \
      -DHSCARA_WERROR=ON >/dev/null
cmake --build "$here/build-asan" -j"$jobs"
(cd "$here/build-asan" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j"$jobs")
# Fuzzing, once (not in both builds): the libFuzzer targets of tests/fuzz, built with
# clang under ASan + UBSan, each run deterministically (fixed -seed and -runs).
echo "== fuzzing (libFuzzer, clang, ASan + UBSan) =="
if command -v clang >/dev/null 2>&1 &&
   printf 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n);\nint LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }\n' |
     clang -x c -fsanitize=fuzzer -o /dev/null - >/dev/null 2>&1; then
  cmake -S "$here" -B "$here/build-fuzz" -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DHSCARA_SANITIZE=ON -DHSCARA_FUZZ=ON -DHSCARA_WERROR=ON >/dev/null
  cmake --build "$here/build-fuzz" -j"$jobs" --target fuzz_scenario fuzz_set fuzz_study fuzz_record fuzz_resultsdb hscara
  (cd "$here/build-fuzz" && ctest -L fuzz --output-on-failure -j"$jobs")
else
  echo "fuzzing skipped: clang with libFuzzer not found (scripts/setup.sh installs clang and libclang-rt-dev)"
fi
