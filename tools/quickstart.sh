#!/usr/bin/env bash
# The README's two commands.
#   tools/quickstart.sh demo [ARGS]  install what is missing, build, run the closed-loop simulated injection
#                                    demo (ARGS go to ioct-demo, e.g. --trials 3)
#   tools/quickstart.sh test   install what is missing, build, run every test (non-zero exit on any failure)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
what=${1:-}
case "$what" in
  demo|test) ;;
  *) echo "usage: tools/quickstart.sh demo [ioct-demo arguments] | test (got '${what}')" >&2; exit 2 ;;
esac
if [[ "$what" == test && $# -gt 1 ]]; then
  echo "tools/quickstart.sh test takes no arguments (got '${*:2}'); tools/run_tests.sh reads IOCT_FUZZ_SECONDS" >&2
  exit 2
fi
"$root/tools/setup.sh"
cd "$root"
if [[ "$what" == demo ]]; then
  exec "$root/tools/demo.sh" "${@:2}"
fi
"$root/tools/run_tests.sh"
