#!/usr/bin/env bash
# Builds the whole project with AddressSanitizer and UndefinedBehaviorSanitizer
# (preset `asan`, into build-asan/) and runs its unit and dds tests there
# (ctest labels unit and dds; the system tests need root and network
# namespaces and are left to scripts/test.sh). Any sanitizer report fails
# the test it happens in. Extra arguments go to ctest, e.g. -R Formats.
# Slow: the instrumented build of everything, then every test at about a
# third of its usual speed.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset asan >/dev/null
# MARTHS_SANITIZE_TARGETS="test_formats test_config": build only those (and
# give ctest a matching -R), for a quick look at a few tests.
if [ -n "${MARTHS_SANITIZE_TARGETS:-}" ]; then
  # shellcheck disable=SC2086
  cmake --build build-asan -j"$(nproc)" --target ${MARTHS_SANITIZE_TARGETS}
else
  cmake --build build-asan -j"$(nproc)"
fi
# Leaks are reported at exit; halt_on_error: the first report fails the test.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:halt_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
ctest --test-dir build-asan --output-on-failure -L 'unit|dds' "$@"
