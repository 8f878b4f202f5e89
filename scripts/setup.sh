#!/usr/bin/env bash
# Installs what marths needs on Debian 12 (bookworm), all from Debian's
# packages, and builds it into build/. Safe to run again: it installs only
# what is missing and rebuilds incrementally.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config
  cyclonedds-dev cyclonedds-tools          # DDS C API, idlc, ddsperf
  libsundials-dev                          # ARKODE / CVODE 6.4
  libsuitesparse-dev                       # KLU and CHOLMOD sparse solvers
  libeigen3-dev libyaml-cpp-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libhdf5-dev                              # the recorder's MAT v7.3 files
  libceres-dev                             # calibration, sysid fit (least squares)
  libfftw3-dev                             # sysid: spectra (H1, Welch)
  libgtest-dev libbenchmark-dev            # tests, benchmarks
  python3-numpy python3-scipy python3-h5py python3-matplotlib  # checks, report plots
  rt-tests                                 # cyclictest, for the benchmarks
  iptables iproute2 libnetfilter-queue-dev # multi-host tests in network namespaces
  openssl                                  # scripts/make_security.sh (DDS Security certificates)
  libcpp-httplib-dev                       # marths dashboard: the HTTP server (server-sent events)
  chromium chromium-driver python3-selenium  # the dashboard's tests in a headless browser
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j"$(nproc)"
