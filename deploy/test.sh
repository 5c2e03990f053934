#!/usr/bin/env bash
# The whole test suite (README command 2, and what CI runs):
#   1. set up, build (GCC, build/) and run every test with CTest;
#   2. build again with clang under ASan+UBSan with the fuzz harnesses (build-asan/) and run the
#      same suite there, plus every fuzz regression input;
#   3. run each libFuzzer harness for LODSMITH_FUZZ_SECONDS (default 60) from the seed corpora.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 600

GEN=()
command -v ninja >/dev/null 2>&1 && GEN=(-G Ninja)
if [ ! -f build-asan/CMakeCache.txt ]; then
  CXX=clang++ cmake -S . -B build-asan "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DLODSMITH_SANITIZE=ON -DLODSMITH_FUZZ=ON > /dev/null
fi
cmake --build build-asan --parallel "$(nproc)"
# intercept_tls_get_addr=0: LeakSanitizer (clang 14) can misread a dlopen'd library's dynamic TLS
# block as glibc 2.19's layout and crash in its exit-time scan ("Tracer caught signal 11") after
# every test passed (google/sanitizers#1322); it did so after OpenImageIO's WebP reader ran.
# Leaks are still found everywhere else (heap, stacks, static TLS).
export ASAN_OPTIONS=abort_on_error=1:intercept_tls_get_addr=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS="suppressions=$PWD/tests/lsan.supp"
[ -x /usr/bin/llvm-symbolizer-14 ] && export ASAN_SYMBOLIZER_PATH=/usr/bin/llvm-symbolizer-14
ctest --test-dir build-asan --output-on-failure --parallel "$(nproc)" --timeout 900

bash tests/fuzz/run.sh build-asan "${LODSMITH_FUZZ_SECONDS:-60}"
