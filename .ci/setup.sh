#!/bin/sh
# Installs what jamix needs on Debian (as root, or with sudo when available),
# then configures and builds into ./build. Used by both README commands and CI.
set -eu
cd "$(dirname "$0")/.."

PACKAGES="cmake g++ make pkg-config libeigen3-dev libgsl-dev libboost-graph-dev libgtest-dev \
libtomlplusplus-dev nlohmann-json3-dev libcli11-dev libfmt-dev libcairo2-dev python3"

missing=""
for p in $PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "jamix setup: installing$missing"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $missing || {
    $SUDO apt-get update -q && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q $missing; }
fi

# JAMIX_MARCH (environment) picks another -march, e.g. JAMIX_MARCH=x86-64-v3 or none, to check that the
# suite holds for builds that round differently (docs/ARCHITECTURE.md, "Determinism").
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release ${JAMIX_MARCH:+-DJAMIX_MARCH=$JAMIX_MARCH}
cmake --build build -j "$(nproc)"
