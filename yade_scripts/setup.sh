#!/usr/bin/env bash
# Install what the package needs (Debian packages, YADE headers, the contact-law plugin).
# Idempotent: when everything is in place it only checks, in a few seconds.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# `setup.sh liggghts` installs only LIGGGHTS and MPI's launcher (for the side-by-side benchmark)
if [ "${1:-}" = "liggghts" ]; then
  packages=(liggghts openmpi-bin)
else
  packages=(yade python3-numpy python3-pandas python3-matplotlib python3-pytest python3-vtk9
          g++ libboost-dev python3-dev libeigen3-dev libopenmpi-dev libcgal-dev ca-certificates)
fi
missing=()
while read -r name status; do
  [ "$status" = "installed" ] || missing+=("$name")
done < <(for p in "${packages[@]}"; do
           printf '%s %s\n' "$p" "$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || echo none)"
         done)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q "${missing[@]}"
fi
[ "${1:-}" = "liggghts" ] || /usr/bin/python3 "$here/contact_law/build.py" "$@"  # [--target native|portable]
