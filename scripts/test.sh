#!/usr/bin/env bash
# Sets up marths and runs every test (unit and DDS-on-loopback).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
ctest --test-dir build --output-on-failure "$@"
