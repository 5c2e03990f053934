#!/usr/bin/env bash
# The whole test suite: set up, build, run every test with CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 600
