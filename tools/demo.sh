#!/usr/bin/env bash
# The project's main job: the closed-loop simulated injection demo (ioct-demo), on a built checkout.
# Arguments are passed to ioct-demo (e.g. --trials 3 --seed 7 --json results.json).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
exec build/bin/ioct-demo "$@"
