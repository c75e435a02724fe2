#!/usr/bin/env bash
# Installs the Debian 12 packages listed in tools/debian-packages.txt that are missing (as root, or via
# sudo), then configures and builds the release preset. Safe to run again: it installs nothing that is
# already there and rebuilds only what changed.
#   tools/setup.sh             packages + build
#   tools/setup.sh --training  also the optional training packages (tools/debian-packages-training.txt)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
lists=("$root/tools/debian-packages.txt")
[[ "${1:-}" == "--training" ]] && lists+=("$root/tools/debian-packages-training.txt")

missing=()
for list in "${lists[@]}"; do
  while read -r pkg; do
    [[ -z "$pkg" || "$pkg" == \#* ]] && continue
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$pkg")
    fi
  done < <(sed 's/#.*//; s/[[:space:]]*$//' "$list")
done
if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

cd "$root"
cmake --preset release > /dev/null
jobs=$(nproc)
cmake --build --preset release -j "$jobs"
