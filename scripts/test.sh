#!/usr/bin/env bash
# Builds softankle and runs every test. Installs the Debian packages it needs first (scripts/install-deps.sh).
#   bash scripts/test.sh          release build with warnings as errors (build/ci)
#   bash scripts/test.sh --asan   the same suite under AddressSanitizer + UndefinedBehaviorSanitizer (build/asan)
#   bash scripts/test.sh --tsan   the tests that start threads (tests/CMakeLists.txt's list) under ThreadSanitizer
#                                 (build/tsan)
set -euo pipefail
cd "$(dirname "$0")/.."
preset=ci
if [ "${1:-}" = "--asan" ]; then preset=asan; fi
if [ "${1:-}" = "--tsan" ]; then preset=tsan; fi
bash scripts/install-deps.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j "$(nproc)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1
ctest --preset "$preset" -j "$(nproc)"
