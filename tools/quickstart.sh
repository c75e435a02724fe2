#!/usr/bin/env bash
# The README's two commands.
#   tools/quickstart.sh demo   install what is missing, build, run the closed-loop simulated injection demo
#   tools/quickstart.sh test   install what is missing, build, run every test (non-zero exit on any failure)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
what=${1:-}
case "$what" in
  demo|test) ;;
  *) echo "usage: tools/quickstart.sh demo|test (got '${what}')" >&2; exit 2 ;;
esac
"$root/tools/setup.sh"
cd "$root"
if [[ "$what" == demo ]]; then
  exec "$root/tools/demo.sh"
fi
"$root/tools/run_tests.sh"
