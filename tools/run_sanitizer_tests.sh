#!/usr/bin/env bash
# The sanitizer stages of CI (tools/run_tests.sh; figures and coverage in docs/safety.md, "Sanitizer
# stages in CI"). Each stage configures its preset, builds only the test programs of the safety-relevant
# parts and runs their tests; a sanitizer report fails the test that made it, and so the run.
#   asan  preset asan (RelWithDebInfo -O1, ASan + UBSan): firmware, hal, drivers and proto unit tests and
#         host's readers of outside bytes (NRRD, NPZ, .vol, B-scan assembler, microscope receiver)
#   tsan  preset tsan (RelWithDebInfo -O1, TSan): the programs with threads: firmware (controller channels,
#         host link), proto (connection, link session), hal (Modbus port), host's microscope receiver
# Usage: tools/run_sanitizer_tests.sh [asan] [tsan]   (no argument: both). IOCT_SANITIZER_JOBS (default:
# the number of cores) sets the build's and CTest's parallelism. Prints each stage's build and test time.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
jobs=${IOCT_SANITIZER_JOBS:-$(nproc)}
stages=("$@")
[[ ${#stages[@]} -gt 0 ]] || stages=(asan tsan)

# Stop at the first report and fail (UBSan's -fno-sanitize-recover=all is set in CMakeLists.txt); what
# the caller set is appended, so it can add options but the defaults below come first.
export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_init_order=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1${TSAN_OPTIONS:+:$TSAN_OPTIONS}"

launcher=()
if command -v ccache > /dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

# run_stage PRESET BUILD_DIR PROGRAM...: configure, build PROGRAMs, run the tests labelled with their names.
run_stage() {
  local preset=$1 dir=$2
  shift 2
  local programs=("$@")
  local labels
  labels="^($(IFS='|'; echo "${programs[*]}"))\$"
  local log="$dir/sanitizer-stage.log"
  local start=$SECONDS
  echo "-- $preset: configure and build ${programs[*]} (-j $jobs; log $log)"
  mkdir -p "$dir"
  if ! { cmake --preset "$preset" "${launcher[@]}" && cmake --build "$dir" -j "$jobs" --target "${programs[@]}"; } \
      > "$log" 2>&1; then
    tail -n 40 "$log"
    echo "the $preset stage did not build; log above ($log)" >&2
    return 1
  fi
  local build_s=$((SECONDS - start))
  start=$SECONDS
  local status=0
  ctest --test-dir "$dir" -L "$labels" -j "$jobs" --no-tests=error --output-on-failure || status=$?
  local test_s=$((SECONDS - start))
  echo "-- $preset: build ${build_s} s, tests ${test_s} s"
  return "$status"
}

for stage in "${stages[@]}"; do
  [[ $stage == asan || $stage == tsan ]] || { echo "unknown sanitizer stage '$stage'; accepted: asan, tsan" >&2; exit 2; }
done
failed=()
for stage in "${stages[@]}"; do
  case "$stage" in
    asan) run_stage asan build-asan-rel ioct_firmware_tests ioct_firmware_allocation_tests ioct_hal_tests \
                    ioct_drivers_tests ioct_proto_tests ioct_host_io_tests ;;
    tsan) run_stage tsan build-tsan ioct_firmware_tests ioct_proto_tests ioct_hal_tests ioct_host_io_tests ;;
  esac || failed+=("$stage")
done
if [[ ${#failed[@]} -gt 0 ]]; then
  echo "sanitizer stage(s) failed: ${failed[*]}" >&2
  exit 1
fi
