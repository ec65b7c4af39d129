#!/usr/bin/env bash
# Installs the Debian packages hscara builds with, only those that are missing.
# Safe to run many times; needs root (or sudo) on a Debian/Ubuntu machine.
set -euo pipefail
pkgs=(build-essential cmake pkg-config
      libcmocka-dev libyaml-dev libsundials-dev
      libplplot-dev plplot-driver-cairo libmatio-dev zlib1g-dev
      liblapack-dev liblapacke-dev
      libsuitesparse-dev
      clang libclang-rt-dev
      python3 python3-numpy python3-scipy python3-pandas python3-pytest
      libsqlite3-dev sqlite3 libnlopt-dev libopenmpi-dev openmpi-bin
      libzip-dev                             # fmu: the FMU archive
      gcc-mingw-w64-x86-64 wine64            # fmu: binaries/win64 and its test under wine
      chromium libxml2-utils unzip           # report's browser test, plot/fmu tests
      libmodbus-dev rt-tests                 # hscara rt --modbus; cyclictest for bench/rt_bench
      python3-pymodbus python3-serial-asyncio)  # the Modbus client of test_rt_modbus
# the report's plotting library comes from npm: Debian's nodejs and npm unless a Node.js
# that brings its own npm is installed already
command -v npm >/dev/null 2>&1 || pkgs+=(nodejs npm)

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
