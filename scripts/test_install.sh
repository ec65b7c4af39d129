#!/usr/bin/env bash
# Consumer tests of an installed hscara: installs the build in BUILD_DIR into a temporary
# prefix, then builds and runs the examples against that copy only, three ways:
#   pkg-config with gcc (C11), and the static library through pkg-config --static;
#   find_package(hscara) with clang (C11);
#   find_package(hscara) with the C++ compiler (the examples compiled as C++17).
# Then the Python package's tests (python3 -m pytest) against the installed library.
# Usage: bash scripts/test_install.sh BUILD_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:?usage: test_install.sh BUILD_DIR}" && pwd)"
work="$(mktemp -d "${TMPDIR:-/tmp}/hscara-install.XXXXXX")"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
libdir="$(dirname "$(find "$prefix" -name 'libhscara.so' -print -quit)")"
export PKG_CONFIG_PATH="$libdir/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
examples=(plant_at_rest run_scenario own_controller own_solver)
for f in "$prefix/bin/hscara" "$prefix/share/man/man1/hscara.1" "$prefix/include/hscara/hscara.h" \
         "$libdir/libhscara.a" "$libdir/cmake/hscara/hscaraConfig.cmake"; do
  [ -e "$f" ] || { echo "install: $f missing" >&2; exit 1; }
done
"$prefix/bin/hscara" --version

run_examples() { # DIR LABEL: runs each example program in DIR, quietly unless it fails
  local dir="$1" label="$2" ex log
  for ex in "${examples[@]}"; do
    log="$dir/$ex.log"
    if ! LD_LIBRARY_PATH="$libdir" "$dir/$ex" >"$log" 2>&1; then
      echo "examples ($label): $ex FAILED" >&2; cat "$log" >&2; exit 1
    fi
  done
  echo "examples ($label): ${#examples[@]} passed, 0 failed"
}

echo "== examples: pkg-config + gcc (shared, then static) =="
mkdir -p "$work/pc" "$work/pc-static"
for ex in "${examples[@]}"; do
  # shellcheck disable=SC2046
  gcc -std=c11 -Wall -Wextra -Werror -O2 "$here/examples/$ex.c" -o "$work/pc/$ex" \
      $(pkg-config --cflags --libs hscara) -lm
done
run_examples "$work/pc" "pkg-config, gcc"
# shellcheck disable=SC2046
gcc -std=c11 -O2 "$here/examples/run_scenario.c" -o "$work/pc-static/run_scenario" \
    $(pkg-config --cflags hscara) "$libdir/libhscara.a" \
    $(pkg-config --static --libs hscara | sed 's/-lhscara//')
if ldd "$work/pc-static/run_scenario" | grep -q libhscara; then
  echo "examples: the static build links libhscara.so" >&2; exit 1
fi
"$work/pc-static/run_scenario" >"$work/pc-static/log" 2>&1 ||
  { cat "$work/pc-static/log" >&2; exit 1; }
echo "examples (pkg-config --static, gcc): run_scenario passed"

cmake_examples() { # LABEL CC [CMAKE ARGS...]
  local label="$1" cc="$2" dir="$work/cmake-$1"; shift 2
  CC="$cc" cmake -S "$here/examples" -B "$dir" -DCMAKE_PREFIX_PATH="$prefix" \
      -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
  cmake --build "$dir" -j"$(nproc)" >/dev/null
  run_examples "$dir" "find_package, $label"
}
if command -v clang >/dev/null; then
  echo "== examples: find_package + clang =="
  cmake_examples clang clang
else
  echo "examples: clang not installed: skipped (scripts/setup.sh installs it)"
fi
echo "== examples: find_package + C++ =="
cmake_examples cxx gcc -DHSCARA_EXAMPLES_CXX=ON -DCMAKE_CXX_FLAGS="-Wall -Wextra -Werror"

[ -d "$here/python/tests" ] || exit 0
echo "== Python package against the installed library =="
py=/usr/bin/python3 # Debian's, with python3-numpy etc. (a PATH python3 may be another)
[ -x "$py" ] || py=python3
# the installed package, finding the installed library by itself (no HSCARA_LIBRARY)
env -u HSCARA_LIBRARY HSCARA_BIN="$prefix/bin/hscara" \
  PYTHONPATH="$prefix/lib/python3/dist-packages" PYTHONDONTWRITEBYTECODE=1 \
  "$py" -m pytest -q -p no:cacheprovider "$here/python/tests"
env -u HSCARA_LIBRARY PYTHONPATH="$prefix/lib/python3/dist-packages" PYTHONDONTWRITEBYTECODE=1 \
  "$py" -c 'import hscara, sys; sys.exit(not hscara.__file__.startswith(sys.argv[1]))' \
  "$prefix" || { echo "python: the installed package was not the one imported" >&2; exit 1; }
