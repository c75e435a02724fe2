#!/usr/bin/env bash
# Runs the whole test suite on an already set-up checkout (tools/setup.sh built the release preset):
#   1. the libFuzzer targets (clang-14, ASan + UBSan) for a bounded time each,
#   2. every CTest test of the release build (unit, integration, benchmark smoke runs),
#   3. the sanitizer stages (tools/run_sanitizer_tests.sh): the safety-relevant unit tests under ASan +
#      UBSan and under TSan, each stage built on its own (docs/safety.md, "Sanitizer stages in CI").
# Exits non-zero on any failure. IOCT_FUZZ_SECONDS (default 15) sets the time per fuzz target.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
fuzz_seconds=${IOCT_FUZZ_SECONDS:-15}

echo "== fuzz targets (${fuzz_seconds} s each, ASan + UBSan)"
cmake --preset fuzz > /dev/null
cmake --build --preset fuzz -j "$(nproc)" > /dev/null
for fuzzer in build-fuzz/bin/ioct-fuzz-*; do
  corpus=$(mktemp -d)
  # Seeds, where a target has them: tests/fuzz/seeds/<name> (ioct-fuzz-heidelberg-vol -> heidelberg_vol).
  seeds=tests/fuzz/seeds/$(basename "$fuzzer" | sed 's/^ioct-fuzz-//; s/-/_/g')
  [[ -d $seeds ]] || seeds=""
  echo "-- $(basename "$fuzzer")"
  if ! "$fuzzer" -max_total_time="$fuzz_seconds" -max_len=8192 -print_final_stats=0 "$corpus" \
      ${seeds:+"$seeds"} < /dev/null > "$corpus.log" 2>&1; then
    tail -n 40 "$corpus.log"
    echo "fuzz target $(basename "$fuzzer") failed; reproducer and log above" >&2
    exit 1
  fi
  grep -E "^Done [0-9]+ runs" "$corpus.log" || true
  rm -rf "$corpus" "$corpus.log"
done

echo "== ctest (release build)"
ctest --preset release

echo "== sanitizer stages (ASan + UBSan, TSan)"
tools/run_sanitizer_tests.sh asan tsan
